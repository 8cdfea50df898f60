#!/usr/bin/env bash
# The distributed system's benchmark, on this host: the transport's floor (a Fast DDS ping-pong of the control
# loop's messages and QoS), lockstep ticks per second (of the mission, as the coordinator times it from its first
# period to the end, against the floor's three one-way hops a tick needs; and with start-up and shut-down, as the
# launcher times the run), and realtime latency from a robot's state to the command computed from it being
# applied, for 3, 6 and 12 robots. Prints a Markdown table. The missions run as caging-launch places them (lockstep
# pinned, realtime not); the floor is also measured with both ends pinned to one core, for comparison. A tick's
# own floor is measured per team size: a TeamCommand to N robot processes and their N RobotStates back (the two
# hops of a tick that fan out and in, pinned and scheduled as caging-launch runs the coordinator and the robots,
# on SCHED_BATCH), plus the one-to-one floor's one way (the measurement). The floors are measured as
# the missions run, with the host's idle CPUs polling (caging-launch --cpu-idle poll, its default, asked for
# here all the same); the one-to-one floor is also measured with them halting, for comparison. And the CPU a
# lockstep tick takes, every process's
# (its figures' mission_cpu_s, all threads), over the CPUs: the least a tick could take if the work of a tick
# packed those CPUs full.
#
#   deploy/bench-distributed.sh [BUILD_DIR]        (default: build; domains 90-99 are used)
set -euo pipefail
cd "$(dirname "$0")/.."
bin="${1:-build}/bin"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

"$bin/caging-pingpong" --role echo --domain 90 > /dev/null &
floor=$("$bin/caging-pingpong" --role ping --domain 90 --count 5000 --cpu-idle poll)
wait
echo "Transport floor (ping-pong, 5000 round trips): $floor"
"$bin/caging-pingpong" --role echo --domain 90 > /dev/null &
halting=$("$bin/caging-pingpong" --role ping --domain 90 --count 5000)
wait
echo "The same with the idle CPUs halting: $halting"
cpus=($(python3 -c 'import os; print(*sorted(os.sched_getaffinity(0)))'))
taskset -c "${cpus[0]}" "$bin/caging-pingpong" --role echo --domain 90 > /dev/null &
same_core=$(taskset -c "${cpus[0]}" "$bin/caging-pingpong" --role ping --domain 90 --count 5000 --cpu-idle poll)
wait
echo "The same with both ends on CPU ${cpus[0]}: $same_core"
one_way=$(echo "$floor" | grep -o 'one_way_us_p50 [0-9.]*' | grep -o '[0-9.]*$')
# The fan-out and fan-in round trip of N robots, in microseconds (p50).
fan_floor() {
  local n=$1 i
  for ((i = 0; i < n; i++)); do
    taskset -c "${cpus[$(((1 + i) % ${#cpus[@]}))]}" chrt --batch 0 "$bin/caging-pingpong" --role fan-robot --id $i --robots "$n" \
      --domain 90 > /dev/null &
  done
  taskset -c "${cpus[0]}" chrt --batch 0 "$bin/caging-pingpong" --role fan-hub --robots "$n" --domain 90 --count 3000 --cpu-idle poll |
    grep -o 'rtt_us_p50 [0-9.]*' | grep -o '[0-9.]*$'
  wait
}
echo
echo "| robots | lockstep ticks/s | lockstep us/tick | tick / 3 one-way hops | tick's floor (us) | tick / tick's floor | CPU a tick (us) | CPU bound of a tick (us) | CPU bound / tick's floor | lockstep ticks/s with start-up | realtime latency p50 (us) | realtime latency p99 (us) | realtime deadline misses |"
echo "|---|---|---|---|---|---|---|---|---|---|---|---|---|"
domain=91
for scene in paper_scene paper_scene_6_robots paper_scene_12_robots; do
  config=config/$scene.textproto
  # Pinned over every CPU, as the floor is, whatever else the host runs (the default, auto, would leave out a busy one).
  "$bin/caging-launch" --config "$config" --out "$work/$scene-lockstep" --domain $domain --pin-cpus on --quiet || true
  steps=$(grep -o '"steps": [0-9]*' "$work/$scene-lockstep/summary.json" | grep -o '[0-9]*$')
  wall=$(grep -o '"wall_time_s": [0-9.e+-]*' "$work/$scene-lockstep/summary.json" | grep -o '[0-9.e+-]*$')
  robots=$(grep -o '"robots": [0-9]*' "$work/$scene-lockstep/summary.json" | grep -o '[0-9]*$')
  fan=$(fan_floor "$robots")
  domain=$((domain + 1))
  # Realtime for 20 simulated seconds (formation and grip): enough periods for the latency figures.
  sed 's/^  max_sim_time_s: .*/  max_sim_time_s: 20/' "$config" > "$work/$scene-20s.textproto"
  "$bin/caging-launch" --config "$work/$scene-20s.textproto" --out "$work/$scene-realtime" --domain $domain \
    --mode realtime --cpu-idle poll --quiet || true
  domain=$((domain + 1))
  python3 - "$work/$scene-realtime/logs" "$steps" "$wall" "$robots" "$work/$scene-lockstep/logs/coordinator.json" \
    "$one_way" "$fan" "${#cpus[@]}" <<'PY'
import glob, json, os, statistics, sys
logs, steps, wall, robots = sys.argv[1], int(sys.argv[2]), float(sys.argv[3]), sys.argv[4]
one_way, fan, cpus = float(sys.argv[6]), float(sys.argv[7]), int(sys.argv[8])
lockstep_logs = os.path.dirname(sys.argv[5])
cpu_us = 1e6 * sum(json.load(open(f)).get("mission_cpu_s", 0) for f in glob.glob(lockstep_logs + "/*.json")) / steps
# The mission's own ticks: from the first period's control to the end, as the coordinator timed them.
mission = json.load(open(sys.argv[5]))["mission_wall_time_s"]
figures = [json.load(open(f)) for f in glob.glob(logs + "/robot-*.json")]
p50 = statistics.median(f["latency_state_to_command_us_p50"] for f in figures)
p99 = max(f["latency_state_to_command_us_p99"] for f in figures)
misses = sum(json.load(open(f)).get("deadline_misses", 0) for f in glob.glob(logs + "/*.json"))
tick_us = 1e6 * mission / steps
tick_floor = fan + one_way
print(f"| {robots} | {steps / mission:.0f} | {tick_us:.0f} | {tick_us / (3 * one_way):.2f} | {tick_floor:.0f} | "
      f"{tick_us / tick_floor:.2f} | {cpu_us:.0f} | {cpu_us / cpus:.0f} | {cpu_us / cpus / tick_floor:.2f} | "
      f"{steps / wall:.0f} | {p50:.0f} | "
      f"{p99:.0f} | {misses:.0f} |")
PY
done
# The kernel's DAMON memory monitor, where it runs, sets a realtime mission's latency tail (docs/distributed.md):
# as the launcher read it for the last realtime mission.
damon=$(grep -o '"damon_sample_us": [0-9.e+]*' "$work/$scene-realtime/logs/recorder.json" | grep -o '[0-9.e+]*$' || true)
echo
echo "The kernel's DAMON memory monitor: $(python3 -c "s = float('${damon:-0}'); print(f'on, a sample every {s / 1000:.0f} ms' if s > 0 else 'off')")"
