// Checks the run.mcap of a run that was killed mid-way with the reference reader @mcap/core
// (docs/recording.md, "Who writes it, and why"):
//   node mcap_killed.mjs RUN_DIR --launcher-killed | --agent-killed ID
// - --launcher-killed: the file has no summary; the streaming reader reads it to its end without
//   an error (it ends at a complete chunk), and every robot's messages there are the first rows
//   of its CSV, value by value (the agents went on a little longer);
// - --agent-killed ID: the launcher closed the file: the indexed reader validates it (summary,
//   CRCs), every robot's messages are all the rows of its CSV (robot ID's ends where it was
//   killed), /log names the fault, and the run's stop says it failed.
// Either way at least one message per robot and per edge, each edge's messages at the first
// rows of its receiver, /consensus at most the rows every robot has, every message fits its
// schema.
import { McapIndexedReader, McapStreamReader } from "@mcap/core";
import { decompress } from "fzstd";
import { readFileSync, readdirSync } from "node:fs";
import { join } from "node:path";
import { conforms } from "./schema_check.mjs";

const fail = (message) => {
  console.error(`mcap_killed: ${message}`);
  process.exit(1);
};
const dir = process.argv[2];
const launcherKilled = process.argv.includes("--launcher-killed");
const agentAt = process.argv.indexOf("--agent-killed");
const victim = agentAt > 0 ? process.argv[agentAt + 1] : undefined;
if (!dir || launcherKilled === (victim !== undefined))
  fail("usage: node mcap_killed.mjs RUN_DIR --launcher-killed | --agent-killed ID");
const decompressHandlers = { zstd: (data, size) => decompress(data, new Uint8Array(Number(size))) };
const bytes = new Uint8Array(readFileSync(join(dir, "run.mcap")));

// The whole file through the streaming reader: the records a crash leaves.
const stream = new McapStreamReader({ decompressHandlers });
stream.append(bytes);
const schemas = new Map(), channels = new Map(), byTopic = new Map();
let footer = false, total = 0;
try {
  for (let record; (record = stream.nextRecord()); ) {
    if (record.type === "Schema") schemas.set(record.id, JSON.parse(new TextDecoder().decode(record.data)));
    if (record.type === "Channel") {
      channels.set(record.id, record);
      if (!byTopic.has(record.topic)) byTopic.set(record.topic, []);
    }
    if (record.type === "Footer") footer = true;
    if (record.type !== "Message") continue;
    const channel = channels.get(record.channelId);
    if (!channel) fail(`a message on channel ${record.channelId}, which no Channel record declared`);
    const value = JSON.parse(new TextDecoder().decode(record.data));
    const problem = conforms(value, schemas.get(channel.schemaId), channel.topic);
    if (problem) fail(problem);
    byTopic.get(channel.topic).push(value);
    ++total;
  }
} catch (e) {
  fail(`the streaming reader failed on the file (${bytes.length} bytes): ${e.message}`);
}
if (launcherKilled) {
  if (footer) fail("the file has a footer: the launcher was not killed mid-run");
} else {
  // The launcher outlived the agent and closed the file: the indexed reader validates it.
  const readable = {
    size: async () => BigInt(bytes.length),
    read: async (offset, length) => bytes.subarray(Number(offset), Number(offset + length)),
  };
  const reader = await McapIndexedReader.Initialize({ readable, decompressHandlers });
  let indexed = 0;
  for await (const _ of reader.readMessages({ validateCrcs: true })) ++indexed;
  if (indexed !== total || BigInt(total) !== reader.statistics.messageCount)
    fail(`${indexed} messages indexed, ${total} streamed, statistics say ${reader.statistics.messageCount}`);
}

// Every robot's messages are the first rows of its CSV (all of them when the launcher lived).
const csvs = readdirSync(dir).filter((f) => /^robot_\d+\.csv$/.test(f));
if (csvs.length === 0) fail(`no robot CSV in ${dir}`);
const rowTimes = new Map();
let fewest = Infinity;
const counts = [];
for (const csv of csvs) {
  const id = csv.match(/\d+/)[0];
  const text = readFileSync(join(dir, csv), "utf8");
  // A row the kill cut short is not a row (the launcher reads whole rows only).
  const lines = text.slice(0, text.lastIndexOf("\n")).split("\n");
  const header = lines[0].split(",");
  const messages = byTopic.get(`/robot_${id}/state`) ?? [];
  if (messages.length === 0) fail(`/robot_${id}/state has no message`);
  if (messages.length > lines.length - 1)
    fail(`/robot_${id}/state has ${messages.length} messages, ${csv} only ${lines.length - 1} rows`);
  if (!launcherKilled && messages.length !== lines.length - 1)
    fail(`/robot_${id}/state has ${messages.length} messages for the ${lines.length - 1} rows of ${csv}`);
  messages.forEach((m, k) => {
    const cells = lines[k + 1].split(",");
    header.forEach((name, c) => {
      const [, field, index] = name.match(/^([a-z]+)(\d*)$/);
      const got = index ? (m[field] ?? [])[Number(index) - 1] : m[field];
      const want = Number(cells[c]);
      const same = Number.isFinite(want) ? got === want : got === null || (field === "qdot" && m.qdot === undefined);
      if (!same) fail(`robot ${id} row ${k + 1} ${name}: ${csv} has ${cells[c]}, run.mcap ${got}`);
    });
  });
  rowTimes.set(id, lines.slice(1).map((line) => Number(line.split(",")[0])));
  fewest = Math.min(fewest, messages.length);
  counts.push(`${id}: ${messages.length}/${lines.length - 1}`);
}
if (victim !== undefined && !rowTimes.has(victim)) fail(`no CSV of the killed robot ${victim}`);
// Each edge's messages sit at the first rows of its receiver (a network model's edges) or of its
// sender (constant delays).
const edges = [...byTopic.keys()].filter((t) => t.startsWith("/edge/"));
if (edges.length === 0) fail("no /edge channel");
for (const topic of edges) {
  const [from, to] = topic.slice("/edge/".length).split("_to_");
  const messages = byTopic.get(topic);
  if (messages.length === 0) fail(`${topic} has no message`);
  const receiver = rowTimes.get(to), sender = rowTimes.get(from);
  const at = (times) => times && messages.every((m, k) => m.t === times[k]);
  if (!at(receiver) && !at(sender)) fail(`${topic}: its messages are not at the first rows of robot ${to} or ${from}`);
}
const spread = byTopic.get("/consensus") ?? [];
if (spread.length > fewest) fail(`/consensus has ${spread.length} messages, robots have ${fewest} rows at least`);
const logs = (byTopic.get("/log") ?? []).map((m) => m.message);
if (!logs.some((m) => m.startsWith("start"))) fail("no start event in /log");
if (victim !== undefined) {
  if (!logs.some((m) => m.startsWith("fault: ") && m.includes(`robot ${victim}`)))
    fail(`/log names no fault of robot ${victim}: ${JSON.stringify(logs)}`);
  if (!logs.includes("stop: run failed")) fail(`/log has no "stop: run failed": ${JSON.stringify(logs)}`);
}
console.log(`mcap_killed: ${total} messages read (${bytes.length} bytes, ${footer ? "closed" : "no summary"}); ` +
  `robot messages/CSV rows ${counts.join(", ")}, equal row by row; ${edges.length} edge channels, ` +
  `${spread.length} /consensus messages`);
