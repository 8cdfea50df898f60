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
# The host's speed drifts from one minute to the next (the floor's round trip p50 has ranged 50-110 us here), so
# the whole measurement, floors included, is made RUNS times in a row: each run's ratios are against that run's
# floors, each run's row is printed, and then the medians over the runs with their ranges.
#
#   deploy/bench-distributed.sh [BUILD_DIR] [--runs RUNS]   (default: build, 5 runs; domains 90-99 are used)
set -euo pipefail
cd "$(dirname "$0")/.."
build=build
runs=5
while [ $# -gt 0 ]; do
  case "$1" in
    --runs)
      [[ "${2:-}" =~ ^[1-9][0-9]*$ ]] || { echo "bench-distributed.sh: --runs needs a whole number of runs from 1 on, got '${2:-}'" >&2; exit 2; }
      runs=$2
      shift 2
      ;;
    -*) echo "bench-distributed.sh: unknown flag '$1' (usage: deploy/bench-distributed.sh [BUILD_DIR] [--runs RUNS])" >&2; exit 2 ;;
    *) build=$1; shift ;;
  esac
done
bin="$build/bin"
[ -x "$bin/caging-launch" ] && [ -x "$bin/caging-pingpong" ] ||
  { echo "bench-distributed.sh: no caging-launch and caging-pingpong in '$bin' (build first, or name the build directory)" >&2; exit 2; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# Every launch and ping-pong says the same of the host (no cpuidle driver, the DAMON monitor): each line once.
exec 2> >(awk '!seen[$0]++ { print; fflush() }' >&2)
cpus=($(python3 -c 'import os; print(*sorted(os.sched_getaffinity(0)))'))

# A ping-pong's round trip p50 and one way p50, in microseconds, as "RTT ONE_WAY": `pingpong CPUS PING_FLAGS...`,
# both ends pinned to CPUS, or where the kernel puts them when CPUS is empty.
pingpong() {
  local pin=()
  [ -n "$1" ] && pin=(taskset -c "$1")
  shift
  "${pin[@]}" "$bin/caging-pingpong" --role echo --domain 90 > /dev/null &
  "${pin[@]}" "$bin/caging-pingpong" --role ping --domain 90 --count 5000 "$@" |
    sed -n 's/.*rtt_us_p50 \([0-9.]*\).*one_way_us_p50 \([0-9.]*\).*/\1 \2/p'
  wait
}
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

# A ping-pong that printed no figure ends the benchmark, said.
no_floor() { echo "bench-distributed.sh: run $run: the ping-pong $1 gave no round trip" >&2; exit 3; }

# One JSON object a line: a run's floors ("floor"), and a team's figures in that run ("team").
rows="$work/rows.jsonl"
for ((run = 1; run <= runs; run++)); do
  echo "run $run of $runs ..." >&2
  read -r rtt one_way < <(pingpong "" --cpu-idle poll) || no_floor "with the idle CPUs polling"
  read -r halting_rtt _ < <(pingpong "") || no_floor "with the idle CPUs halting"
  read -r same_core_rtt _ < <(pingpong "${cpus[0]}" --cpu-idle poll) || no_floor "on one core"
  echo "{\"kind\": \"floor\", \"run\": $run, \"rtt\": $rtt, \"one_way\": $one_way, \"halting_rtt\": $halting_rtt, \"same_core_rtt\": $same_core_rtt}" >> "$rows"
  domain=91
  for scene in paper_scene paper_scene_6_robots paper_scene_12_robots; do
    config=config/$scene.textproto
    out="$work/$run-$scene"
    # Pinned over every CPU, as the floor is, whatever else the host runs (the default, auto, would leave out a busy one).
    "$bin/caging-launch" --config "$config" --out "$out-lockstep" --domain $domain --pin-cpus on --quiet || true
    robots=$(grep -o '"robots": [0-9]*' "$out-lockstep/summary.json" | grep -o '[0-9]*$')
    fan=$(fan_floor "$robots")
    domain=$((domain + 1))
    # Realtime for 20 simulated seconds (formation and grip): enough periods for the latency figures.
    sed 's/^  max_sim_time_s: .*/  max_sim_time_s: 20/' "$config" > "$work/$scene-20s.textproto"
    "$bin/caging-launch" --config "$work/$scene-20s.textproto" --out "$out-realtime" --domain $domain \
      --mode realtime --cpu-idle poll --quiet || true
    domain=$((domain + 1))
    python3 - "$out" "$run" "$one_way" "$fan" "${#cpus[@]}" >> "$rows" <<'PY'
import glob, json, statistics, sys
out, run, one_way, fan, cpus = sys.argv[1], int(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4]), int(sys.argv[5])
summary = json.load(open(out + "-lockstep/summary.json"))
steps = summary["steps"]
lockstep = [json.load(open(f)) for f in glob.glob(out + "-lockstep/logs/*.json")]
cpu_us = 1e6 * sum(f.get("mission_cpu_s", 0) for f in lockstep) / steps
# The mission's own ticks: from the first period's control to the end, as the coordinator timed them.
mission = json.load(open(out + "-lockstep/logs/coordinator.json"))["mission_wall_time_s"]
realtime = [json.load(open(f)) for f in glob.glob(out + "-realtime/logs/*.json")]
robots = [f for f in realtime if "latency_state_to_command_us_p50" in f]
tick_us = 1e6 * mission / steps
tick_floor = fan + one_way
print(json.dumps({
    "kind": "team", "run": run, "robots": summary["robots"],
    "ticks_per_s": steps / mission, "tick_us": tick_us, "tick_over_hops": tick_us / (3 * one_way),
    "tick_floor_us": tick_floor, "tick_over_floor": tick_us / tick_floor, "cpu_us": cpu_us,
    "cpu_bound_us": cpu_us / cpus, "cpu_bound_over_floor": cpu_us / cpus / tick_floor,
    "ticks_per_s_with_start": steps / summary["wall_time_s"],
    "latency_p50_us": statistics.median(f["latency_state_to_command_us_p50"] for f in robots),
    "latency_p99_us": max(f["latency_state_to_command_us_p99"] for f in robots),
    "deadline_misses": sum(f.get("deadline_misses", 0) for f in realtime),
    "damon_sample_us": next((f["damon_sample_us"] for f in realtime if "damon_sample_us" in f), 0)}))
PY
  done
done

python3 - "$rows" <<'PY'
import json, statistics, sys
rows = [json.loads(line) for line in open(sys.argv[1])]
floors = [r for r in rows if r["kind"] == "floor"]
teams = [r for r in rows if r["kind"] == "team"]
def median(values): return statistics.median(values)
def spread(values, fmt):
    return fmt.format(median(values)) + ("" if len(values) == 1 else " (" + fmt.format(min(values)) + "-" + fmt.format(max(values)) + ")")
for key, what in [("rtt", "with the idle CPUs polling"), ("halting_rtt", "with them halting"),
                  ("same_core_rtt", "with both ends on one core")]:
    print(f"Transport floor, ping-pong round trip p50 {what}: {spread([f[key] for f in floors], '{:.1f}')} us")
columns = [("lockstep ticks/s", "ticks_per_s", "{:.0f}"), ("lockstep us/tick", "tick_us", "{:.0f}"),
           ("tick / 3 one-way hops", "tick_over_hops", "{:.2f}"), ("tick's floor (us)", "tick_floor_us", "{:.0f}"),
           ("tick / tick's floor", "tick_over_floor", "{:.2f}"), ("CPU a tick (us)", "cpu_us", "{:.0f}"),
           ("CPU bound of a tick (us)", "cpu_bound_us", "{:.0f}"), ("CPU bound / tick's floor", "cpu_bound_over_floor", "{:.2f}"),
           ("lockstep ticks/s with start-up", "ticks_per_s_with_start", "{:.0f}"),
           ("realtime latency p50 (us)", "latency_p50_us", "{:.0f}"), ("realtime latency p99 (us)", "latency_p99_us", "{:.0f}"),
           ("realtime deadline misses", "deadline_misses", "{:.0f}")]
def table(title, first, groups, cell):
    print()
    print(title)
    print()
    print("| " + " | ".join([first, "robots"] + [c[0] for c in columns]) + " |")
    print("|" + "---|" * (len(columns) + 2))
    for label, group in groups:
        print("| " + " | ".join([label, str(group[0]["robots"])] + [cell(group, c) for c in columns]) + " |")
sizes = sorted({t["robots"] for t in teams})
table("Each run:", "run", [(str(t["run"]), [t]) for t in teams], lambda g, c: c[2].format(g[0][c[1]]))
table("Medians over the runs, the range in brackets:", "runs",
      [(str(len(group)), group) for group in ([t for t in teams if t["robots"] == n] for n in sizes)],
      lambda g, c: spread([t[c[1]] for t in g], c[2]))
# The kernel's DAMON memory monitor, where it runs, sets a realtime mission's latency tail (docs/distributed.md),
# as the launcher read it.
damon = max(t["damon_sample_us"] for t in teams)
print()
print("The kernel's DAMON memory monitor: " + (f"on, a sample every {damon / 1000:.0f} ms" if damon > 0 else "off"))
PY
