// Checks consensus-launch --live with the reference client @foxglove/ws-protocol
// (docs/recording.md, "Live view"):
//   node live_check.mjs ws://127.0.0.1:PORT clients
//     client A from the start and client B once A saw t >= 2 s: both get serverInfo (with the
//     time capability) and the advertised channels, subscribe to all of them, and receive
//     messages that decode with their JSON Schemas, stamped with the clock's (simulated)
//     time; time messages follow the lockstep clock; B, late, still gets the channel list and
//     what comes next.
//   node live_check.mjs ws://127.0.0.1:PORT stuck
//     a client that subscribes and then reads nothing for 10 s is told of dropped messages
//     (more than any report it read before the stall ended counted).
import wsProtocol from "@foxglove/ws-protocol"; // CommonJS: no named exports
import WebSocket from "ws";
import { conforms } from "./schema_check.mjs";

const { FoxgloveClient } = wsProtocol;

const [url, mode] = process.argv.slice(2);
const fail = (message) => {
  console.error(`live_check: ${message}`);
  process.exit(1);
};
setTimeout(() => fail("timed out after 120 s"), 120000).unref();

function connect(name, onRobotTime) {
  return new Promise((resolve) => {
    const client = new FoxgloveClient({ ws: new WebSocket(url, [FoxgloveClient.SUPPORTED_SUBPROTOCOL]) });
    const seen = { name, channels: new Map(), schemas: new Map(), bySub: new Map(), robots: new Map(), times: [], first: undefined, info: undefined };
    client.on("error", (e) => fail(`${name}: ${e?.message ?? e}`));
    client.on("serverInfo", (info) => (seen.info = info));
    client.on("advertise", (channels) => {
      if (!seen.info) fail(`${name}: advertise before serverInfo`);
      if (!seen.info.capabilities.includes("time")) fail(`${name}: no time capability`);
      for (const c of channels) {
        if (c.encoding !== "json" || c.schemaEncoding !== "jsonschema") fail(`${name}: ${c.topic} is not JSON with a JSON Schema`);
        seen.channels.set(c.id, c);
        seen.schemas.set(c.id, JSON.parse(c.schema));
        seen.bySub.set(client.subscribe(c.id), c.id);
      }
      for (const topic of ["/robot_1/state", "/consensus", "/log"])
        if (![...seen.channels.values()].some((c) => c.topic === topic)) fail(`${name}: ${topic} not advertised`);
      if (![...seen.channels.values()].some((c) => c.topic.startsWith("/edge/"))) fail(`${name}: no /edge channel`);
    });
    client.on("time", ({ timestamp }) => {
      const last = seen.times.at(-1);
      if (last !== undefined && timestamp < last) fail(`${name}: time went back from ${last} to ${timestamp}`);
      seen.times.push(timestamp);
    });
    client.on("message", ({ subscriptionId, timestamp, data }) => {
      const id = seen.bySub.get(subscriptionId);
      const channel = seen.channels.get(id);
      const value = JSON.parse(new TextDecoder().decode(data));
      const problem = conforms(value, seen.schemas.get(id), channel.topic);
      if (problem) fail(`${name}: ${problem}`);
      if (channel.topic.endsWith("/state")) {
        if (timestamp !== BigInt(Math.round(value.t * 1e9))) fail(`${name}: ${channel.topic} t = ${value.t} stamped ${timestamp}`);
        if (seen.first === undefined) seen.first = value.t;
        seen.robots.set(channel.topic, value.t);
        onRobotTime?.(value.t);
      }
    });
    resolve({ client, seen });
  });
}

if (mode === "clients") {
  let b;
  let aReached = 0;
  const a = await connect("client A", (t) => {
    aReached = Math.max(aReached, t);
    if (!b && t >= 2) b = connect("client B (late)").then((x) => ({ ...x, joinedAt: aReached }));
  });
  await new Promise((resolve) => {
    const check = setInterval(async () => {
      if (!b) return;
      const late = await b;
      const enough = (s) => s.robots.size >= 6 && [...s.robots.values()].every((t) => t >= 5) && s.times.length > 0;
      if (enough(a.seen) && enough(late.seen)) {
        clearInterval(check);
        if (late.seen.first < late.joinedAt - 1) fail(`client B, joined at t = ${late.joinedAt}, got t = ${late.seen.first}`);
        const lastTime = Number(a.seen.times.at(-1)) / 1e9;
        console.log(`client A: ${a.seen.channels.size} channels, ${a.seen.times.length} time messages up to t = ${lastTime} s`);
        console.log(`client B joined at t = ${late.joinedAt} s, first state at t = ${late.seen.first} s`);
        a.client.close();
        late.client.close();
        resolve();
      }
    }, 100);
  });
  process.exit(0);
} else if (mode === "stuck") {
  // A raw client: subscribes to everything, then stops reading its socket for 10 s.
  const ws = new WebSocket(url, [FoxgloveClient.SUPPORTED_SUBPROTOCOL]);
  let subscribed = false, resumed = false, droppedBefore = 0;
  ws.on("message", (data, isBinary) => {
    if (isBinary) return;
    const message = JSON.parse(data.toString());
    if (message.op === "advertise" && !subscribed) {
      subscribed = true;
      ws.send(JSON.stringify({ op: "subscribe", subscriptions: message.channels.map((c, i) => ({ id: i + 1, channelId: c.id })) }));
      setTimeout(() => {
        ws._socket.pause();
        console.log("stuck client: reads nothing for 10 s");
        setTimeout(() => {
          resumed = true;
          ws._socket.resume();
        }, 10000);
      }, 200);
    }
    if (message.op === "status" && /dropped/.test(message.message)) {
      // The count is of all drops so far. One told before the stall ended was read before it
      // began: on a loaded machine the server's sending falls behind a client that reads
      // everything, and it drops then too. The stall's own report counts more.
      const count = Number(/dropped (\d+)/.exec(message.message)?.[1] ?? NaN);
      if (!Number.isFinite(count)) fail(`a drop report without a count: ${message.message}`);
      if (!resumed) {
        console.log(`before the stall (the server fell behind a reading client): ${message.message}`);
        droppedBefore = Math.max(droppedBefore, count);
        return;
      }
      if (count <= droppedBefore) return;
      console.log(`stuck client was told: ${message.message}`);
      ws.close();
      process.exit(0);
    }
  });
  ws.on("close", () => fail("the server closed the connection before telling of drops"));
  ws.on("error", (e) => fail(e.message));
} else {
  fail("usage: node live_check.mjs URL clients|stuck");
}
