// Checks a run folder's run.mcap with the reference reader @mcap/core (docs/recording.md):
//   node mcap_check.mjs RUN_DIR [--cuts N] [--log-clock wall] [--step H] [--edges-at receiver]
//                       [--latency BOUND [--latency-floor F]] [--ready]
// - the indexed reader opens it (magic at both ends, footer, summary and its CRC, statistics,
//   chunk indexes) and reads every message with chunk CRCs checked; the data section CRC is
//   recomputed here;
// - every message decodes as JSON and fits its channel's JSON Schema;
// - every robot's /robot_<id>/state messages equal its CSV row by row, value by value;
// - /consensus has one message per row, /log the run's start and stop (with --ready, its ready
//   event too), the metadata the run;
// - log times: simulated time t (the default) or, with --log-clock wall, Unix time of the run's
//   start + t, as the metadata says;
// - with --edges-at receiver --latency BOUND: every /edge message has a measured_latency in
//   [0, BOUND) s;
// - with --step H --latency BOUND (a real-time run's network.csv): every /edge message has a
//   measured_latency in [0, BOUND) s equal to network.csv's latency_ns of that row / 1e9, no
//   larger than the largest latency its receiver measured (robot_<id>.json), and the samples
//   they name are among those the receiver counted;
// - with --cuts N: the file cut at N random byte offsets is read by the streaming reader up
//   to its last complete chunk, message for message.
import { McapIndexedReader, McapStreamReader } from "@mcap/core";
import { crc32 } from "@foxglove/crc";
import { decompress } from "fzstd";
import { readFileSync, readdirSync } from "node:fs";
import { join } from "node:path";
import { conforms } from "./schema_check.mjs";

const fail = (message) => {
  console.error(`mcap_check: ${message}`);
  process.exit(1);
};
const dir = process.argv[2];
if (!dir) fail("usage: node mcap_check.mjs RUN_DIR [--cuts N]");
const cutsAt = process.argv.indexOf("--cuts");
const cuts = cutsAt > 0 ? Number(process.argv[cutsAt + 1]) : 0;
const clockAt = process.argv.indexOf("--log-clock");
const logClock = clockAt > 0 ? process.argv[clockAt + 1] : "simulated";
const decompressHandlers = { zstd: (data, size) => decompress(data, new Uint8Array(Number(size))) };

const bytes = new Uint8Array(readFileSync(join(dir, "run.mcap")));
const readable = {
  size: async () => BigInt(bytes.length),
  read: async (offset, length) => bytes.subarray(Number(offset), Number(offset + length)),
};
const reader = await McapIndexedReader.Initialize({ readable, decompressHandlers });
if (!reader.statistics) fail("no Statistics record in the summary");
if (reader.chunkIndexes.length === 0) fail("no chunk indexes in the summary");
if (reader.chunkIndexes.length !== reader.statistics.chunkCount)
  fail(`${reader.chunkIndexes.length} chunk indexes, statistics say ${reader.statistics.chunkCount}`);
const dataCrc = crc32(bytes.subarray(0, Number(reader.dataEndOffset)));
if (reader.dataSectionCrc === undefined) fail("no data section CRC");
if (dataCrc !== reader.dataSectionCrc) fail(`data section CRC ${dataCrc}, Data End says ${reader.dataSectionCrc}`);

const byTopic = new Map();
const schemaOf = new Map();
for (const [id, channel] of reader.channelsById) {
  const schema = reader.schemasById.get(channel.schemaId);
  if (!schema || schema.encoding !== "jsonschema" || channel.messageEncoding !== "json")
    fail(`channel ${channel.topic} is not JSON with a JSON Schema`);
  schemaOf.set(id, JSON.parse(new TextDecoder().decode(schema.data)));
  byTopic.set(channel.topic, []);
}
let total = 0;
for await (const message of reader.readMessages({ validateCrcs: true })) {
  const channel = reader.channelsById.get(message.channelId);
  const value = JSON.parse(new TextDecoder().decode(message.data));
  const problem = conforms(value, schemaOf.get(message.channelId), channel.topic);
  if (problem) fail(problem);
  byTopic.get(channel.topic).push({ logTime: message.logTime, value });
  ++total;
}
if (BigInt(total) !== reader.statistics.messageCount)
  fail(`${total} messages read, statistics say ${reader.statistics.messageCount}`);

// Every robot's messages are its CSV.
const csvs = readdirSync(dir).filter((f) => /^robot_\d+\.csv$/.test(f));
if (csvs.length === 0) fail(`no robot CSV in ${dir}`);
let rows = 0;
const timeOffsets = new Set();
for (const csv of csvs) {
  const id = csv.match(/\d+/)[0];
  const lines = readFileSync(join(dir, csv), "utf8").trim().split("\n");
  const header = lines[0].split(",");
  const messages = byTopic.get(`/robot_${id}/state`);
  if (!messages) fail(`no channel /robot_${id}/state`);
  if (messages.length !== lines.length - 1)
    fail(`/robot_${id}/state has ${messages.length} messages, ${csv} ${lines.length - 1} rows`);
  for (let r = 1; r < lines.length; ++r) {
    const cells = lines[r].split(",").map(Number);
    const m = messages[r - 1].value;
    header.forEach((name, c) => {
      const [, field, index] = name.match(/^([a-z]+)(\d*)$/);
      const got = index ? (m[field] ?? [])[Number(index) - 1] : m[field];
      const want = cells[c];
      const same = Number.isFinite(want) ? got === want : got === null || (field === "qdot" && m.qdot === undefined);
      if (!same) fail(`robot ${id} row ${r} ${name}: ${csv} has ${lines[r].split(",")[c]}, run.mcap ${got}`);
    });
    const offset = messages[r - 1].logTime - BigInt(Math.round(cells[0] * 1e9));
    timeOffsets.add(offset);
  }
  rows += lines.length - 1;
}
// One time base for every message: t itself, or the run's start in Unix time + t.
if (timeOffsets.size !== 1) fail(`log time - t takes ${timeOffsets.size} values, expected one`);
const [offset] = timeOffsets;
if (logClock === "simulated" && offset !== 0n) fail(`log time is t + ${offset} ns, expected t`);
if (logClock === "wall" && (offset < BigInt(Date.now() - 86400e3) * 1000000n || offset > BigInt(Date.now()) * 1000000n))
  fail(`log time - t = ${offset} ns is not a start within the last day in Unix time`);
const consensus = byTopic.get("/consensus");
if (consensus.length !== rows / csvs.length) fail(`/consensus has ${consensus.length} messages for ${rows / csvs.length} rows`);
const logs = byTopic.get("/log").map((m) => m.value.message);
if (!logs.some((m) => m.startsWith("start"))) fail("no start event in /log");
if (!logs.some((m) => m.startsWith("stop"))) fail("no stop event in /log");
if (process.argv.includes("--ready") && !logs.some((m) => m.startsWith("ready")))
  fail("no ready event in /log");
const edges = [...byTopic.keys()].filter((t) => t.startsWith("/edge/"));
// --latency-floor F: latencies down to -F s pass (hosts whose clocks are converted by a measured
// offset: within its uncertainty a latency may come out a little below 0).
const floorAt = process.argv.indexOf("--latency-floor");
const floor = floorAt > 0 ? Number(process.argv[floorAt + 1]) : 0;
if (edges.length === 0 || edges.some((t) => byTopic.get(t).length === 0)) fail("an /edge channel is missing or empty");
// With --edges-at receiver (a network model's or a real-time run's edges), each edge's messages
// are at its receiver's rows, one per row.
const edgesAt = process.argv.indexOf("--edges-at");
if (edgesAt > 0) {
  const side = process.argv[edgesAt + 1];
  if (side !== "receiver") fail(`--edges-at ${side}: only receiver is known`);
  for (const topic of edges) {
    const to = topic.slice("/edge/".length).split("_to_")[1];
    const rowTimes = byTopic.get(`/robot_${to}/state`).map((m) => m.value.t);
    const times = byTopic.get(topic).map((m) => m.value.t);
    if (times.length !== rowTimes.length || times.some((t, k) => t !== rowTimes[k]))
      fail(`${topic}: ${times.length} messages, not one at each of robot ${to}'s ${rowTimes.length} rows`);
    const latencyAt = process.argv.indexOf("--latency");
    if (latencyAt > 0) {
      const bound = Number(process.argv[latencyAt + 1]);
      for (const m of byTopic.get(topic)) {
        const got = m.value.measured_latency;
        if (!Number.isFinite(got) || got < -floor || got >= bound)
          fail(`${topic} at t = ${m.value.t}: measured_latency ${got}, expected a latency in [${-floor}, ${bound}) s`);
      }
    }
  }
  console.log(`mcap_check: every /edge channel at its receiver's rows`);
}
// With --step H and a network.csv (output.network_trace), each receiver row's /edge message says
// what network.csv says of that step: the age of the sample used (applied_delay = delay H) and
// whether the sample due was lost.
const stepAt = process.argv.indexOf("--step");
if (stepAt > 0) {
  const h = Number(process.argv[stepAt + 1]);
  const latencyAt = process.argv.indexOf("--latency");
  const bound = latencyAt > 0 ? Number(process.argv[latencyAt + 1]) : undefined;
  const lines = readFileSync(join(dir, "network.csv"), "utf8").trim().split("\n");
  const header = "step,from,to,used,delay,lost" + (bound === undefined ? "" : ",latency_ns");
  if (lines[0] !== header) fail(`network.csv header ${lines[0]}, expected ${header}`);
  const trace = new Map();
  for (const line of lines.slice(1)) {
    const [step, from, to, used, delay, lost, latency] = line.split(",");
    trace.set(`${from}_to_${to}@${step}`, { used: Number(used), delay: Number(delay), lost: lost === "1", latency });
  }
  // What each receiver measured of each in-edge (its metrics file): the largest latency and how
  // many samples it received.
  const measured = new Map();
  if (bound !== undefined)
    for (const topic of edges) {
      const [from, to] = topic.slice("/edge/".length).split("_to_");
      const metrics = JSON.parse(readFileSync(join(dir, `robot_${to}.json`), "utf8"));
      const e = metrics.realtime.edges.find((x) => String(x.from) === from);
      if (!e) fail(`robot_${to}.json has no real-time figures of the edge from ${from}`);
      measured.set(topic, { max: e.latency.max_s, received: e.latency.count, samples: new Set() });
    }
  let compared = 0;
  for (const topic of edges) {
    const edge = topic.slice("/edge/".length);
    for (const m of byTopic.get(topic)) {
      const step = Math.round(m.value.t / h);
      const row = trace.get(`${edge}@${step}`);
      if (!row) fail(`${topic} at t = ${m.value.t}: no network.csv row for step ${step}`);
      if (Math.abs(m.value.applied_delay - row.delay * h) > 1e-12 || m.value.lost !== row.lost)
        fail(`${topic} at step ${step}: ${JSON.stringify(m.value)}, network.csv: ${JSON.stringify(row)}`);
      if (bound !== undefined) {
        const got = m.value.measured_latency;
        if (!Number.isFinite(got) || got < -floor || got >= bound)
          fail(`${topic} at step ${step}: measured_latency ${got}, expected a latency in [${-floor}, ${bound}) s`);
        if (row.latency === "" || got !== Number(row.latency) / 1e9)
          fail(`${topic} at step ${step}: measured_latency ${got}, network.csv latency_ns ${row.latency}`);
        const edge = measured.get(topic);
        if (got > edge.max + 1e-12) fail(`${topic} at step ${step}: ${got} s, above the receiver's largest ${edge.max} s`);
        edge.samples.add(Math.max(0, row.used));
      } else if ("measured_latency" in m.value) {
        fail(`${topic} at step ${step}: a measured_latency where none is measured`);
      }
      ++compared;
    }
  }
  if (compared !== edges.length * (rows / csvs.length))
    fail(`${compared} /edge messages for ${edges.length} edges x ${rows / csvs.length} rows`);
  if (bound !== undefined) {
    let received = 0;
    for (const [topic, edge] of measured) {
      if (edge.samples.size > edge.received || [...edge.samples].some((k) => k > edge.received))
        fail(`${topic}: the rows name ${edge.samples.size} samples, its receiver received ${edge.received}`);
      received += edge.received;
    }
    console.log(`mcap_check: ${compared} /edge messages with a measured_latency in [${-floor}, ${bound}) s, equal to network.csv's ` +
      `latency_ns; ${received} samples received`);
  }
  console.log(`mcap_check: ${compared} /edge messages equal to network.csv`);
}
const metadata = [];
for await (const m of reader.readMetadata()) metadata.push(m);
const run = metadata.find((m) => m.name === "consensus.run");
if (!run) fail("no consensus.run metadata");
for (const key of ["scenario", "seed", "version", "hosts", "log_clock"])
  if (!run.metadata.has(key)) fail(`metadata has no ${key}`);
const scenarioText = readFileSync(join(dir, "scenario.yaml"), "utf8");
if (!run.metadata.get("log_clock").startsWith(logClock)) fail(`metadata says log_clock ${run.metadata.get("log_clock")}, expected ${logClock}`);
if (run.metadata.get("scenario") !== scenarioText) fail("metadata's scenario differs from scenario.yaml");

// Cuts: a streaming reader reads a cut file up to its last complete chunk.
function streamMessages(prefix) {
  const stream = new McapStreamReader({ decompressHandlers });
  stream.append(prefix);
  const out = [];
  for (let record; (record = stream.nextRecord()); )
    if (record.type === "Message") out.push(record);
  return out;
}
if (cuts > 0) {
  // Messages known once each chunk's record is complete, in file order.
  const chunks = [...reader.chunkIndexes].sort((a, b) => Number(a.chunkStartOffset - b.chunkStartOffset));
  const boundaries = [];
  {
    const stream = new McapStreamReader({ decompressHandlers });
    let fed = 0, count = 0;
    for (const c of chunks) {
      const end = Number(c.chunkStartOffset + c.chunkLength);
      stream.append(bytes.subarray(fed, end));
      fed = end;
      for (let record; (record = stream.nextRecord()); ) if (record.type === "Message") ++count;
      boundaries.push({ end, count });
    }
  }
  const all = streamMessages(bytes);
  let seed = 12345;
  const random = () => ((seed = (seed * 1103515245 + 12345) % 2147483648) / 2147483648);
  for (let i = 0; i < cuts; ++i) {
    const cut = Math.floor(random() * bytes.length);
    const expected = boundaries.filter((b) => b.end <= cut).reduce((n, b) => Math.max(n, b.count), 0);
    let got;
    try {
      got = streamMessages(bytes.subarray(0, cut));
    } catch (e) {
      fail(`cut at byte ${cut} of ${bytes.length}: the reader failed: ${e.message}`);
    }
    if (got.length !== expected)
      fail(`cut at byte ${cut}: ${got.length} messages read, ${expected} in its complete chunks`);
    for (let k = 0; k < got.length; ++k)
      if (got[k].channelId !== all[k].channelId || got[k].sequence !== all[k].sequence)
        fail(`cut at byte ${cut}: message ${k} differs from the whole file's`);
    console.log(`cut at byte ${cut} of ${bytes.length}: ${got.length} messages, all of its ${boundaries.filter((b) => b.end <= cut).length} complete chunks`);
  }
}
console.log(`run.mcap: ${total} messages on ${reader.channelsById.size} channels in ${reader.chunkIndexes.length} chunks, ` +
  `${csvs.length} robots x ${rows / csvs.length} rows equal to their CSVs, CRCs valid`);
