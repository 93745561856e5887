// An outside Foxglove WebSocket client for hexapod-live's tests, built on Foxglove's own
// `FoxgloveClient` (@foxglove/ws-protocol), not on our code: it lists the channels, subscribes,
// and decodes every message against the schema its channel advertises (Ajv for JSON schemas,
// protobufjs for protobuf FileDescriptorSets). It prints one JSON object on stdout; any failure
// is a message on stderr and exit status 1.
//
//   node client.js check URL --topics T1,T2 [--count N] [--timeout S]
//     waits for T1.. to be advertised, subscribes to them, decodes N messages of each;
//     prints { channels: [...], messages: { topic: [decoded, ...] } }
//   node client.js hold URL --seconds S [--stall]
//     subscribes to every channel for S seconds and counts what arrives; with --stall it stops
//     reading its socket after subscribing (a client that hangs); prints { counts: {...} }
"use strict";

const { FoxgloveClient } = require("@foxglove/ws-protocol");
const WebSocket = require("ws");
const protobuf = require("protobufjs");
const { FileDescriptorSet } = require("protobufjs/ext/descriptor");
const Ajv2020 = require("ajv/dist/2020").default;

// The Foxglove SDK's server speaks `foxglove.sdk.v1` (the ws-protocol's v1 under its new name).
const SUBPROTOCOL = "foxglove.sdk.v1";

function fail(message) {
  process.stderr.write(`client: ${message}\n`);
  process.exit(1);
}

function args(argv) {
  const [mode, url, ...rest] = argv;
  const opts = { mode, url, topics: [], count: 5, timeout: 20, seconds: 3, stall: false };
  for (let i = 0; i < rest.length; i++) {
    const a = rest[i];
    if (a === "--topics") opts.topics = rest[++i].split(",").filter(Boolean);
    else if (a === "--count") opts.count = Number(rest[++i]);
    else if (a === "--timeout") opts.timeout = Number(rest[++i]);
    else if (a === "--seconds") opts.seconds = Number(rest[++i]);
    else if (a === "--stall") opts.stall = true;
    else fail(`unknown argument ${a}`);
  }
  if (!["check", "hold"].includes(mode) || !url) fail("usage: client.js check|hold URL ...");
  return opts;
}

const ajv = new Ajv2020({ strict: false, allErrors: true });

// A decoder for a channel from what it advertises, or an error naming why there is none.
function decoderFor(channel) {
  if (channel.encoding === "json") {
    if (channel.schemaEncoding !== "jsonschema") {
      throw new Error(`${channel.topic}: json without a jsonschema (${channel.schemaEncoding})`);
    }
    const validate = ajv.compile(JSON.parse(channel.schema));
    const text = new TextDecoder();
    return (data) => {
      const value = JSON.parse(text.decode(data));
      if (!validate(value)) {
        throw new Error(`${channel.topic}: ${ajv.errorsText(validate.errors)}`);
      }
      return value;
    };
  }
  if (channel.encoding === "protobuf") {
    if (channel.schemaEncoding !== "protobuf") {
      throw new Error(`${channel.topic}: protobuf without its descriptor (${channel.schemaEncoding})`);
    }
    const set = FileDescriptorSet.decode(Buffer.from(channel.schema, "base64"));
    const type = protobuf.Root.fromDescriptor(set).lookupType(channel.schemaName);
    return (data) => {
      const bytes = new Uint8Array(data.buffer, data.byteOffset, data.byteLength);
      const message = type.decode(bytes);
      const problem = type.verify(message);
      if (problem) throw new Error(`${channel.topic}: ${problem}`);
      return type.toObject(message, { longs: Number, enums: Number, defaults: true });
    };
  }
  throw new Error(`${channel.topic}: unknown encoding ${channel.encoding}`);
}

function main() {
  const opts = args(process.argv.slice(2));
  const ws = new WebSocket(opts.url, [SUBPROTOCOL]);
  const client = new FoxgloveClient({ ws });
  const channels = new Map(); // id -> channel
  const byTopic = new Map(); // topic -> channel
  const subscriptions = new Map(); // subscription id -> { channel, decode }
  const decoded = {}; // topic -> [value]
  const counts = {}; // topic -> n
  let serverInfo = null;
  let subscribed = false;

  const limit = setTimeout(() => {
    const missing = opts.topics.filter((t) => !byTopic.has(t));
    const short = opts.topics.filter((t) => (decoded[t] || []).length < opts.count);
    fail(
      `timed out after ${opts.timeout} s: not advertised [${missing}], fewer than ` +
        `${opts.count} messages on [${short}]; advertised [${[...byTopic.keys()]}]`,
    );
  }, (opts.mode === "hold" ? opts.seconds + opts.timeout : opts.timeout) * 1000);

  function subscribe(channel) {
    const decode = decoderFor(channel);
    const id = client.subscribe(channel.id);
    subscriptions.set(id, { channel, decode });
  }

  function maybeStart() {
    if (subscribed || serverInfo === null) return;
    if (opts.mode === "check") {
      if (!opts.topics.every((t) => byTopic.has(t))) return;
      subscribed = true;
      for (const t of opts.topics) subscribe(byTopic.get(t));
    } else {
      subscribed = true;
      for (const c of channels.values()) subscribe(c);
      if (opts.stall) {
        // Stop reading: the server's writes back up into its queue for this client.
        setTimeout(() => ws._socket.pause(), 200);
      }
      setTimeout(finish, opts.seconds * 1000);
    }
  }

  let done = false;
  function finish() {
    if (done) return;
    done = true;
    clearTimeout(limit);
    const out =
      opts.mode === "check"
        ? {
            server: serverInfo,
            channels: [...channels.values()].map((c) => ({
              topic: c.topic,
              encoding: c.encoding,
              schemaName: c.schemaName,
              schemaEncoding: c.schemaEncoding,
              metadata: c.metadata || {},
            })),
            messages: decoded,
          }
        : { counts };
    process.stdout.write(JSON.stringify(out) + "\n", () => process.exit(0));
  }

  client.on("error", (e) => fail(`connection error: ${e && e.message ? e.message : e}`));
  client.on("close", (e) => {
    if (!subscribed || opts.mode === "check") fail(`closed by the server (${e && e.code})`);
  });
  client.on("serverInfo", (info) => {
    serverInfo = { name: info.name, capabilities: info.capabilities };
    maybeStart();
  });
  client.on("advertise", (list) => {
    for (const c of list) {
      channels.set(c.id, c);
      byTopic.set(c.topic, c);
    }
    if (subscribed && opts.mode === "hold") {
      for (const c of list) subscribe(c);
    }
    maybeStart();
  });
  client.on("message", ({ subscriptionId, timestamp, data }) => {
    const sub = subscriptions.get(subscriptionId);
    if (!sub || done) return;
    const topic = sub.channel.topic;
    counts[topic] = (counts[topic] || 0) + 1;
    if (opts.mode === "hold") return;
    let value;
    try {
      value = sub.decode(data);
    } catch (e) {
      fail(`cannot decode a message of ${topic}: ${e.message}`);
    }
    const list = (decoded[topic] = decoded[topic] || []);
    if (list.length < opts.count) list.push({ logTime: Number(timestamp), value });
    if (opts.topics.every((t) => (decoded[t] || []).length >= opts.count)) finish();
  });
}

main();
