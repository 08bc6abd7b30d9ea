// Compares two run folders' run.mcap with the reference reader @mcap/core (docs/recording.md):
//   node mcap_compare.mjs RUN_A RUN_B [--topics REGEX] [--min N]
// Both files hold the same channels (topic, schema name, schema, encoding) among the topics
// REGEX matches (default: every robot's state, every edge, /consensus), and on each such channel
// the same messages in the same order: the same log time and the same bytes. At least N
// (default 1) messages must be compared on every /edge channel REGEX matches, so that two
// empty channels do not pass. /log and the metadata differ by design (writer, command line).
import { McapIndexedReader } from "@mcap/core";
import { decompress } from "fzstd";
import { readFileSync } from "node:fs";
import { join } from "node:path";

const fail = (message) => {
  console.error(`mcap_compare: ${message}`);
  process.exit(1);
};
const [a, b] = process.argv.slice(2, 4);
if (!a || !b) fail("usage: node mcap_compare.mjs RUN_A RUN_B [--topics REGEX] [--min N]");
const option = (name, fallback) => {
  const at = process.argv.indexOf(name);
  return at > 0 ? process.argv[at + 1] : fallback;
};
const topics = new RegExp(option("--topics", "^(/robot_\\d+/state|/edge/.*|/consensus)$"));
const least = Number(option("--min", "1"));
const decompressHandlers = { zstd: (data, size) => decompress(data, new Uint8Array(Number(size))) };

async function read(dir) {
  const bytes = new Uint8Array(readFileSync(join(dir, "run.mcap")));
  const readable = {
    size: async () => BigInt(bytes.length),
    read: async (offset, length) => bytes.subarray(Number(offset), Number(offset + length)),
  };
  const reader = await McapIndexedReader.Initialize({ readable, decompressHandlers });
  const channels = new Map();  // topic -> { description, messages }
  for (const [, channel] of reader.channelsById) {
    if (!topics.test(channel.topic)) continue;
    const schema = reader.schemasById.get(channel.schemaId);
    const description = JSON.stringify([schema.name, schema.encoding, new TextDecoder().decode(schema.data),
      channel.messageEncoding]);
    channels.set(channel.topic, { description, messages: [] });
  }
  for await (const m of reader.readMessages({ validateCrcs: true })) {
    const channel = channels.get(reader.channelsById.get(m.channelId).topic);
    if (channel) channel.messages.push({ logTime: m.logTime, data: Buffer.from(m.data) });
  }
  return channels;
}

const [left, right] = [await read(a), await read(b)];
const names = [...left.keys()].sort();
if (names.join(" ") !== [...right.keys()].sort().join(" "))
  fail(`the channels differ: ${names.join(" ")} against ${[...right.keys()].sort().join(" ")}`);
if (names.length === 0) fail(`no channel matches ${topics}`);
let compared = 0, edgeMessages = 0;
for (const topic of names) {
  const [x, y] = [left.get(topic), right.get(topic)];
  if (x.description !== y.description) fail(`${topic}: schema or encoding differs`);
  if (x.messages.length !== y.messages.length)
    fail(`${topic}: ${x.messages.length} messages in ${a}, ${y.messages.length} in ${b}`);
  if (topic.startsWith("/edge/") && x.messages.length < least)
    fail(`${topic}: ${x.messages.length} messages, expected at least ${least}`);
  x.messages.forEach((m, k) => {
    const n = y.messages[k];
    if (m.logTime !== n.logTime || !m.data.equals(n.data))
      fail(`${topic} message ${k + 1}: ${m.logTime} ${m.data} in ${a}, ${n.logTime} ${n.data} in ${b}`);
  });
  compared += x.messages.length;
  if (topic.startsWith("/edge/")) edgeMessages += x.messages.length;
}
console.log(`mcap_compare: ${compared} messages on ${names.length} channels identical ` +
  `(${edgeMessages} on the /edge channels)`);
