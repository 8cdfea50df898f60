// Reads a run's run.mcap with @mcap/core, an MCAP implementation independent of ours, decodes every message with
// protobufjs from the schemas stored in the file itself (as Foxglove does), and checks it against the run's
// per-step log.
//
//   node check_recording.js --mcap FILE --steps steps.csv [--summary summary.json] [--prefix]
//
// Complete file (default): the indexed reader (summary, statistics, chunk indexes, every CRC) and the streaming
// reader must both read it; message counts per topic equal the log's rows; a few values of every row match.
// --prefix: the file of a killed writer. Only the streaming reader, which tolerates a missing summary, reads it; it
// must yield whole chunks up to some point, and every message it yields must match the same row of the log (the
// log of an uninterrupted run of the same scene and seed).
// Prints what it checked; exits 1 with the reason on the first mismatch.
"use strict";

const fs = require("fs");
const { McapIndexedReader, McapStreamReader } = require("@mcap/core");
const { crc32 } = require("@foxglove/crc");
const protobuf = require("protobufjs");
const descriptor = require("protobufjs/ext/descriptor");

function fail(message) {
  console.error(`check_recording: ${message}`);
  process.exit(1);
}

function parseArgs(argv) {
  const args = { prefix: false };
  for (let i = 2; i < argv.length; ++i) {
    const a = argv[i];
    if (a === "--prefix") args.prefix = true;
    else if (a === "--mcap" || a === "--steps" || a === "--summary") {
      if (i + 1 >= argv.length) fail(`${a} needs a value`);
      args[a.slice(2)] = argv[++i];
    } else fail(`unknown argument '${a}'`);
  }
  if (!args.mcap || !args.steps) fail("usage: check_recording.js --mcap FILE --steps CSV [--summary JSON] [--prefix]");
  return args;
}

function readCsv(path) {
  const lines = fs.readFileSync(path, "utf8").split("\n").filter((l) => l.length > 0);
  const header = lines[0].split(",");
  const column = Object.fromEntries(header.map((name, i) => [name, i]));
  const rows = lines.slice(1).map((l) => l.split(","));
  return { column, rows };
}

// One decoder per schema, built from the FileDescriptorSet the file carries.
function decoders(schemas) {
  const byId = new Map();
  for (const schema of schemas.values()) {
    if (schema.encoding !== "protobuf") fail(`schema ${schema.name}: encoding '${schema.encoding}', not protobuf`);
    const set = descriptor.FileDescriptorSet.decode(schema.data);
    const type = protobuf.Root.fromDescriptor(set).lookupType(schema.name);
    byId.set(schema.id, (bytes) => type.toObject(type.decode(bytes), { longs: Number, enums: String, defaults: true }));
  }
  return byId;
}

function near(a, b, what) {
  // The log prints 10 significant digits.
  if (!(Math.abs(a - b) <= 1e-9 * Math.max(1, Math.abs(b)) + 1e-12)) fail(`${what}: recording ${a}, log ${b}`);
}

const kPhaseNames = {
  PHASE_FORMATION: "formation", PHASE_GRIP: "grip", PHASE_MANIPULATION: "manipulation", PHASE_WAITING: "waiting",
};

// Checks the messages of one topic against the log row of the same step.
function checkAgainstLog(topic, m, log, logTime) {
  const row = log.rows[m.step];
  if (row === undefined) fail(`${topic}: step ${m.step} is not in the log (${log.rows.length} rows)`);
  const c = (name) => Number(row[log.column[name]]);
  near(m.time_s, c("t_s"), `${topic} step ${m.step} time_s`);
  if (logTime !== BigInt(Math.round(c("t_s") * 1e9))) fail(`${topic} step ${m.step}: log_time ${logTime}`);
  if (topic === "/robots/state") {
    m.robots.forEach((r, i) => {
      near(r.pose.x, c(`r${i}_x`), `robot ${i} x at step ${m.step}`);
      near(r.pose.theta_rad, c(`r${i}_theta`), `robot ${i} theta at step ${m.step}`);
      near(r.body_twist.u_m_s, c(`r${i}_u`), `robot ${i} u at step ${m.step}`);
      near(r.wrench_requested.fy_n, c(`r${i}_Fy`), `robot ${i} Fy at step ${m.step}`);
      near(r.wheel_torques_nm[2], c(`r${i}_tau2`), `robot ${i} tau2 at step ${m.step}`);
    });
  } else if (topic === "/phase") {
    if (kPhaseNames[m.phase] !== row[log.column.phase]) fail(`/phase step ${m.step}: ${m.phase}, log ${row[2]}`);
    near(m.alpha, c("alpha"), `alpha at step ${m.step}`);
    near(m.phase_error_norm, c("phase_error"), `phase_error at step ${m.step}`);
    const circle = row[log.column.r0_circle_error];
    if ((circle === "") !== (m.task_errors.circle_error.length === 0)) fail(`circle error presence at ${m.step}`);
    if (circle !== "") near(m.task_errors.circle_error[0], Number(circle), `r0 circle error at step ${m.step}`);
  } else if (topic === "/object") {
    near(m.position.x, c("object_x"), `object x at step ${m.step}`);
    near(m.velocity.y, c("object_vy"), `object vy at step ${m.step}`);
  }
}

const kPerStep = ["/robots/state", "/phase", "/object"];

// Reads every record the streaming reader yields; returns the decoded messages per topic and whether the file ended
// cleanly (magic, footer).
function streamRead(bytes) {
  const reader = new McapStreamReader({ validateCrcs: true, includeChunks: true });
  reader.append(bytes);
  const schemas = new Map();
  const channels = new Map();
  const messages = new Map();
  let decode;
  let record;
  let chunks = 0;
  while ((record = reader.nextRecord()) !== undefined) {
    if (record.type === "Schema") schemas.set(record.id, record);
    else if (record.type === "Channel") channels.set(record.id, record);
    else if (record.type === "Message") {
      decode = decode || decoders(schemas);
      const channel = channels.get(record.channelId);
      if (!channel) fail(`message on unknown channel ${record.channelId}`);
      if (!decode.has(channel.schemaId)) decode = decoders(schemas);
      const list = messages.get(channel.topic) || [];
      list.push({ logTime: record.logTime, sequence: record.sequence, m: decode.get(channel.schemaId)(record.data) });
      messages.set(channel.topic, list);
    } else if (record.type === "Chunk") ++chunks;
  }
  return { schemas, channels, messages, done: reader.done(), chunks };
}

async function indexedRead(bytes) {
  const readable = {
    size: async () => BigInt(bytes.length),
    read: async (offset, size) => bytes.subarray(Number(offset), Number(offset + size)),
  };
  const reader = await McapIndexedReader.Initialize({ readable });
  const decode = decoders(reader.schemasById);
  const messages = new Map();
  for await (const record of reader.readMessages()) {
    const channel = reader.channelsById.get(record.channelId);
    const list = messages.get(channel.topic) || [];
    list.push({ logTime: record.logTime, sequence: record.sequence, m: decode.get(channel.schemaId)(record.data) });
    messages.set(channel.topic, list);
  }
  return { reader, messages };
}

function checkPerStep(messages, log, expectRows) {
  for (const topic of kPerStep) {
    const list = messages.get(topic) || [];
    if (expectRows !== undefined && list.length !== expectRows) {
      fail(`${topic}: ${list.length} messages, the log has ${expectRows} rows`);
    }
    list.forEach((entry, i) => {
      if (entry.m.step !== i) fail(`${topic}: message ${i} is step ${entry.m.step}`);
      if (entry.sequence !== i) fail(`${topic}: message ${i} has sequence ${entry.sequence}`);
      checkAgainstLog(topic, entry.m, log, entry.logTime);
    });
  }
}

async function main() {
  const args = parseArgs(process.argv);
  const bytes = new Uint8Array(fs.readFileSync(args.mcap));
  const log = readCsv(args.steps);
  const streamed = streamRead(bytes);
  const config = (streamed.messages.get("/config") || [])[0];
  if (!config) fail("no /config message");
  if (!config.m.config_text.includes("robot_start")) fail("/config: config_text is not the scene file");

  if (args.prefix) {
    if (streamed.done) fail("--prefix: the file is complete, it was not cut");
    const steps = (streamed.messages.get("/robots/state") || []).length;
    if (steps === 0) fail("--prefix: no /robots/state message survived");
    if (steps >= log.rows.length) fail(`--prefix: ${steps} steps survived, as many as the whole run`);
    for (const topic of kPerStep) {
      if ((streamed.messages.get(topic) || []).length !== steps) fail(`--prefix: ${topic} count differs from ${steps}`);
    }
    checkPerStep(streamed.messages, log, undefined);
    console.log(`check_recording: prefix of ${bytes.length} bytes: ${streamed.chunks} whole chunks, ${steps} ` +
                `steps of ${log.rows.length} read by McapStreamReader, all equal to the log`);
    return;
  }

  if (!streamed.done) fail("the streaming reader did not reach the footer and magic");
  const { reader, messages } = await indexedRead(bytes);
  checkPerStep(messages, log, log.rows.length);
  for (const topic of kPerStep) {
    if (streamed.messages.get(topic).length !== log.rows.length) fail(`streaming reader: ${topic} count`);
  }

  const stats = reader.statistics;
  let total = 0;
  for (const list of messages.values()) total += list.length;
  if (Number(stats.messageCount) !== total) fail(`statistics: ${stats.messageCount} messages, read ${total}`);
  if (Number(stats.chunkCount) !== reader.chunkIndexes.length) fail("statistics: chunk count");
  for (const [id, count] of stats.channelMessageCounts) {
    const topic = reader.channelsById.get(id).topic;
    if (Number(count) !== (messages.get(topic) || []).length) fail(`statistics: ${topic} count ${count}`);
  }

  // DataEnd's CRC covers the file from its first byte up to DataEnd.
  const dataEnd = Number(reader.footer.summaryStart) - 13;
  const crc = crc32(bytes.subarray(0, dataEnd));
  if (reader.dataSectionCrc !== crc) fail(`data section CRC ${reader.dataSectionCrc}, computed ${crc}`);

  const transitions = (messages.get("/phase/transitions") || []).map((e) => e.m.to);
  const expected = ["PHASE_GRIP", "PHASE_MANIPULATION", "PHASE_WAITING", "PHASE_DONE"];
  if (args.summary) {
    const summary = JSON.parse(fs.readFileSync(args.summary, "utf8"));
    const s = (messages.get("/summary") || [])[0];
    if (!s) fail("no /summary message");
    if (s.m.success !== summary.success || s.m.steps !== summary.steps) fail("/summary differs from summary.json");
    if (summary.success && transitions.join() !== expected.join()) fail(`transitions: ${transitions.join()}`);
    const entries = summary.phase_entry_times_s;
    (messages.get("/phase/transitions") || []).forEach((e) => {
      const name = e.m.to.replace("PHASE_", "").toLowerCase();
      near(e.m.time_s, entries[name], `entry time of ${name}`);
    });
  }
  const obstacles = (messages.get("/obstacles") || [])[0];
  if (!obstacles || obstacles.m.obstacles.length === 0) fail("no /obstacles message, or no obstacle in it");

  const counts = [...messages].map(([topic, list]) => `${topic} ${list.length}`).join(", ");
  console.log(`check_recording: ${bytes.length} bytes, ${reader.chunkIndexes.length} chunks, ${total} messages ` +
              `(${counts}); indexed and streaming readers agree with the log's ${log.rows.length} rows; CRCs valid`);
}

main().catch((e) => fail(e.stack || String(e)));
