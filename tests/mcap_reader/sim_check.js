// The tests' driver: runs caging-sim and hands its recording to check_recording.js.
//
//   node sim_check.js --sim BIN --config FILE --out DIR complete
//       one run to its end; the recording must be complete and agree with its log and summary.
//   node sim_check.js --sim BIN --config FILE --out DIR killed
//       one run to its end for reference, then the same run killed with SIGKILL once its run.mcap holds a third of
//       the reference's bytes; what it left must read as a prefix that agrees with the reference's log.
"use strict";

const fs = require("fs");
const path = require("path");
const { spawn, spawnSync } = require("child_process");

function fail(message) {
  console.error(`sim_check: ${message}`);
  process.exit(1);
}

const args = { mode: undefined };
for (let i = 2; i < process.argv.length; ++i) {
  const a = process.argv[i];
  if (["--sim", "--config", "--out"].includes(a)) args[a.slice(2)] = process.argv[++i];
  else if (a === "complete" || a === "killed") args.mode = a;
  else fail(`unknown argument '${a}'`);
}
if (!args.sim || !args.config || !args.out || !args.mode) {
  fail("usage: sim_check.js --sim BIN --config FILE --out DIR complete|killed");
}

function runToEnd(dir) {
  fs.rmSync(dir, { recursive: true, force: true });
  const r = spawnSync(args.sim, ["--config", args.config, "--out", dir, "--quiet"], { encoding: "utf8" });
  if (r.status !== 0) fail(`${args.sim} exited ${r.status}: ${r.stderr}`);
}

function check(extra) {
  const r = spawnSync(process.execPath, [path.join(__dirname, "check_recording.js"), ...extra], { stdio: "inherit" });
  if (r.status !== 0) process.exit(1);
}

// Busy-waits (the run takes a fraction of a second) until run.mcap reaches `bytes`, then kills the run.
// Resolves true when it was killed, false when it ended first.
function runAndKill(dir, bytes) {
  fs.rmSync(dir, { recursive: true, force: true });
  const child = spawn(args.sim, ["--config", args.config, "--out", dir, "--quiet"], { stdio: "ignore" });
  const mcap = path.join(dir, "run.mcap");
  const summary = path.join(dir, "summary.json");
  for (;;) {
    let size = 0;
    try {
      size = fs.statSync(mcap).size;
    } catch (e) {
      // not created yet
    }
    if (size >= bytes) {
      child.kill("SIGKILL");
      break;
    }
    if (fs.existsSync(summary)) break;  // it finished before it could be killed
  }
  return new Promise((resolve) => child.on("exit", (code, signal) => resolve(signal === "SIGKILL")));
}

async function main() {
  const reference = path.join(args.out, "reference");
  runToEnd(reference);
  const steps = path.join(reference, "steps.csv");
  if (args.mode === "complete") {
    check(["--mcap", path.join(reference, "run.mcap"), "--steps", steps, "--summary",
           path.join(reference, "summary.json")]);
    return;
  }
  const killedDir = path.join(args.out, "killed");
  const third = Math.floor(fs.statSync(path.join(reference, "run.mcap")).size / 3);
  for (let attempt = 0; attempt < 5; ++attempt) {
    if (await runAndKill(killedDir, third)) {
      check(["--mcap", path.join(killedDir, "run.mcap"), "--steps", steps, "--prefix"]);
      return;
    }
  }
  fail("caging-sim finished each time before it could be killed");
}

main().catch((e) => fail(e.stack || String(e)));
