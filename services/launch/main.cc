// caging-launch: the distributed mission on this host. It starts the coordinator, the environment and one robot
// process per robot of the scene, records the mission from the wire (a recorder participant of its own), shows
// progress, and writes the same summary.json and steps.csv as caging-sim, plus every process's figures.
//
//   caging-launch --config FILE --out DIR [--mode lockstep|realtime] [--agent dtmc|fsm] [--seed N] [--domain D]
//                 [--transport shm|udp] [--discovery-server IP:PORT] [--profiles FILE] [--quiet] [--record-only]
//                 [--standby] [--fault SPEC]... [--max-restarts N] [--realtime-priority P]
//                 [--pin-cpus auto|on|off] [--cpu-idle poll|halt]
//
// Realtime missions run the coordinator, the environment and the robots on SCHED_RR at priority P (default 20;
// 0 for the normal scheduler), where the system allows it.
// --pin-cpus on pins every process to one CPU of those the launcher may run on (CpuPlan; wire::EnterScheduling says
// why); auto (the default in lockstep) leaves out those that other work holds when it starts (PinnableCpus), and pins
// nothing where that leaves none; where the mission then slows down for good (TickRateWatch), it probes the CPUs again
// and moves every process as that finds them. Realtime missions are not pinned unless asked: their processes wake
// together at every period, and a core that has work is better taken by whichever is free. Pinned lockstep processes
// also run on SCHED_BATCH (--scheduler batch): woken by a sample, they wait for the process on their CPU that is still
// delivering or computing, which blocks soon, instead of preempting it; the launcher's recorder runs there at nice 5,
// behind them.
// --cpu-idle poll (the default when it starts the processes) keeps the host's idle CPUs polling while it runs
// (wire::IdleCpuPolling): waking a halted CPU is the dearest part of a delivery on a virtual machine.
// --record-only starts no process: it records a mission whose processes were started by hand (across hosts).
// --agent and --seed then only label the summary: they must match the coordinator's.
//
// Realtime missions are supervised: a process that dies is restarted (after 0.2 s, doubling with each restart of
// the same process, at most --max-restarts times, default 3), resuming the physical state it had from its state
// file in DIR/state. --standby adds a hot-standby coordinator (coordinator-2) and a hot-standby environment
// (environment-2), each taking over when the one leading falls silent. --fault injects a fault at a mission time (see
// services/dds/faults.h for SPEC); summary.json lists every fault with when it was injected, detected and recovered.
//
// Ctrl-C, or a process dying that cannot be restarted (lockstep, or out of restarts), stops every process. Exit code: 0 the mission succeeded, 1 it failed, 2 bad input
// (nothing written), 3 a process failed or the run was interrupted.
#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <optional>
#include <set>
#include <tuple>

#include "caging/mission_recorder.h"
#include "caging/run_output.h"
#include "caging/run_recording.h"
#include "fault_tracker.h"
#include "faults.h"
#include "period_matcher.h"
#include "tick_rate_watch.h"
#include "wire.h"

namespace {

using namespace caging;


// The SCHED_RR priority of a realtime mission's processes: above every normal process, well below the kernel's
// own threads (50 and up on a PREEMPT_RT kernel).
constexpr int kDefaultRealtimePriority = 20;

constexpr const char* kUsage =
    "usage: caging-launch --config FILE --out DIR [--mode lockstep|realtime] [--agent dtmc|fsm] [--seed N]\n"
    "                     [--domain D]\n"
    "                     [--transport shm|udp] [--discovery-server IP:PORT] [--profiles FILE] [--quiet]\n"
    "                     [--record-only] [--standby] [--fault SPEC]... [--max-restarts N]\n"
    "                     [--realtime-priority P] [--pin-cpus auto|on|off] [--cpu-idle poll|halt]\n";

struct Child {
  std::string name;
  pid_t pid = -1;
  int status = 0;
  bool exited = false;
  // What it takes to start it again.
  std::string binary, log_path;
  std::vector<std::string> args;
  int restarts = 0;
  std::optional<std::chrono::steady_clock::time_point> restart_at;
  bool killed_once = false;  // it died of a signal at some point: it may have left shared-memory files
  int cpu_index = 0;         // into CpuPlan
};

// Where the processes of the mission run when they are pinned, by index into the CPUs the launcher may use (taken
// modulo their number): the environment and the coordinator, whose parts of a tick come one after the other, share
// index 0, so that the measurement passes between them on one core; robot i runs on index 1 + i, round-robin from
// the next core on; the recorder and the standbys on index 1. Nowhere in particular when pinning is off. On a
// single CPU each process is pinned to it all the same, for the SCHED_BATCH that comes with a pinned lockstep
// process (3 robots on one CPU: 296-325 us a tick against 391-423 on the normal scheduler, 2026-12-22).
struct CpuPlan {
  std::vector<int> allowed;
  std::optional<int> For(int index) const {
    if (allowed.empty()) return std::nullopt;
    return allowed[static_cast<size_t>(index) % allowed.size()];
  }
};

// --pin-cpus auto: the CPUs the launcher may use, but those where a woken SCHED_BATCH thread pinned there would
// wait for other work (wire::BatchWaitShares, over a tenth of a second before the processes start), said on
// stderr. Such a thread waits for whatever runs on its CPU to block or use up its slice, and a CPU that another
// process holds stretched every tick. A 3-robot mission with a busy loop on the second CPU (2026-12-22): 3.5 ms a
// tick pinned over both CPUs, 0.29 pinned to the free one, 0.45 not pinned. The probe waited 3-4 % of the time on
// an idle CPU (for the CPU to wake), 74 % beside that loop, 5-6 % beside another mission (its processes block
// soon), 2-3 % beside a busy loop on SCHED_IDLE (which a woken batch thread preempts: pinned over both the mission
// took 177-195 us a tick). Work that leaves the CPU free much of the time costs less than leaving the CPU out: a
// loop busy for 30 % of every 20 ms (the probe waiting 25 %), 0.24 ms a tick pinned over both against 0.30 on the
// free one; busy for 60 % (45-50 %), 0.42 against 0.31. Load that comes after the start is seen once it slows the
// mission down for good (TickRateWatch): the CPUs are probed again then, with the mission running (beside it the
// probe waited 65-70 % on the CPU a busy loop had taken). `allowed`: the launcher's own CPUs.
constexpr double kHeldCpuWaitShare = 0.35;
constexpr std::chrono::milliseconds kCpuProbeWindow{100};
std::vector<int> PinnableCpus(const std::vector<int>& allowed) {
  const std::map<int, double> shares = wire::BatchWaitShares(allowed, kCpuProbeWindow);
  std::vector<int> free;
  std::string held;
  for (int cpu : allowed) {
    const auto share = shares.find(cpu);
    if (share == shares.end() || share->second < kHeldCpuWaitShare) {
      free.push_back(cpu);
      continue;
    }
    held += (held.empty() ? "" : ", ") + std::string("CPU ") + std::to_string(cpu) + " (a thread woken there for " +
            std::to_string(kCpuProbeWindow.count()) + " ms waited " + std::to_string(std::lround(100 * share->second)) +
            " % of the time)";
  }
  if (!held.empty()) {
    std::string used;
    for (int cpu : free) used += (used.empty() ? "" : ",") + std::to_string(cpu);
    std::cerr << "caging-launch: other work holds " << held << ": "
              << (free.empty() ? std::string("the processes are not pinned")
                               : "the processes are pinned to CPU " + used + " only")
              << " (--pin-cpus on pins them over every CPU all the same)\n";
  }
  return free;
}

// Starts binary with args, its output appended to log_path.
Child Spawn(const std::string& name, const std::string& binary, const std::vector<std::string>& args,
            const std::string& log_path) {
  Child child;
  child.name = name;
  child.binary = binary;
  child.args = args;
  child.log_path = log_path;
  const pid_t pid = fork();
  if (pid < 0) throw std::runtime_error("fork failed for " + name);
  if (pid == 0) {
    const int fd = open(log_path.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
    if (fd >= 0) {
      dup2(fd, STDOUT_FILENO);
      dup2(fd, STDERR_FILENO);
      close(fd);
    }
    std::vector<char*> argv;
    argv.push_back(const_cast<char*>(binary.c_str()));
    for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    execv(binary.c_str(), argv.data());
    std::perror(("exec " + binary).c_str());
    _exit(127);
  }
  child.pid = pid;
  return child;
}

// Reaps children that exited; returns the first one that failed (non-zero or by a signal), or null.
Child* Reap(std::vector<Child>& children) {
  Child* failed = nullptr;
  for (Child& c : children) {
    if (c.exited || c.restart_at) continue;
    int status = 0;
    if (waitpid(c.pid, &status, WNOHANG) == c.pid) {
      c.exited = true;
      c.status = status;
      if (!(WIFEXITED(status) && WEXITSTATUS(status) == 0) && !failed) failed = &c;
    }
  }
  return failed;
}

// A killed participant leaves its shared-memory files in /dev/shm (Fast DDS 2.9's `fastdds shm clean` does not
// recognise them as zombies). A Fast DDS file no live process maps is debris: it is removed with its lock file and
// semaphore. Files other participants still use, of this mission or any other, are mapped and stay.
void RemoveSharedMemoryDebris() {
  namespace fs = std::filesystem;
  const caging::dds::SharedMemoryLock lock;  // no participant is between making its files and mapping them
  std::set<std::string> mapped;
  std::error_code error;
  for (const auto& proc : fs::directory_iterator("/proc", error)) {
    std::ifstream maps(proc.path() / "maps");
    std::string line;
    while (std::getline(maps, line)) {
      const size_t at = line.find("/dev/shm/");
      if (at != std::string::npos) mapped.insert(line.substr(at + 9));
    }
  }
  for (const auto& entry : fs::directory_iterator("/dev/shm", error)) {
    const std::string name = entry.path().filename();
    if (name.rfind("fastrtps_", 0) != 0 || (name.size() > 3 && name.substr(name.size() - 3) == "_el")) continue;
    if (mapped.count(name)) continue;
    fs::remove(entry.path(), error);
    fs::remove(fs::path("/dev/shm") / (name + "_el"), error);
    fs::remove(fs::path("/dev/shm") / ("sem." + name + "_mutex"), error);
  }
}

// Asks every process still running to stop, and makes sure it does, cleaning after any it had to kill.
void StopAll(std::vector<Child>& children, std::chrono::milliseconds grace) {
  bool killed = false;
  for (Child& c : children) {
    if (!c.exited) kill(c.pid, SIGCONT);  // a frozen one must run to stop
    if (!c.exited) kill(c.pid, SIGTERM);
  }
  const auto deadline = std::chrono::steady_clock::now() + grace;
  for (Child& c : children) {
    while (!c.exited) {
      int status = 0;
      if (waitpid(c.pid, &status, WNOHANG) == c.pid) {
        c.exited = true;
        c.status = status;
      } else if (std::chrono::steady_clock::now() > deadline) {
        kill(c.pid, SIGKILL);
        waitpid(c.pid, &status, 0);
        c.exited = true;
        c.status = status;
        killed = true;
      } else {
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
      }
    }
    if (WIFSIGNALED(c.status) && WTERMSIG(c.status) == SIGKILL) killed = true;
    c.killed_once = c.killed_once || WIFSIGNALED(c.status);
  }
  if (killed) RemoveSharedMemoryDebris();
}

std::string Describe(const Child& c) {
  if (WIFEXITED(c.status)) return c.name + " exited with code " + std::to_string(WEXITSTATUS(c.status));
  if (WIFSIGNALED(c.status)) return c.name + " was killed by signal " + std::to_string(WTERMSIG(c.status));
  return c.name + " ended";
}

// Everything crossing the wire for one tick, as the recorder collects it.
using Tick = PeriodSamples;

}  // namespace

int main(int argc, char** argv) {
  wire::InstallStopSignals();
  wire::ServiceOptions options;
  Scene scene;
  std::string out_dir, agent_name, mode_name;
  wire::Mode mode = wire::Mode::kLockstep;
  std::uint64_t seed = 0;
  bool quiet = false;
  bool record_only = false;  // the processes run elsewhere (other hosts): only record
  bool standby = false;
  int max_restarts = 3;
  std::vector<wire::FaultSpec> planned_faults;
  std::vector<std::string> common_args;
  std::string pin;
  try {
    std::vector<std::string> value_flags = wire::ServiceValueFlags();
    for (const char* f : {"--out", "--mode", "--agent", "--seed", "--fault", "--max-restarts", "--pin-cpus"}) {
      value_flags.push_back(f);
    }
    value_flags.erase(std::find(value_flags.begin(), value_flags.end(), "--cpu"));  // it places them: --pin-cpus
    const CommandLine flags(argc, argv, value_flags, {"--quiet", "--help", "--record-only", "--standby"});
    if (flags.has("--help")) {
      std::cout << kUsage;
      return 0;
    }
    options = wire::ReadServiceOptions(flags);
    out_dir = flags.Required("--out");
    mode_name = flags.Get("--mode", "lockstep");
    mode = wire::ParseMode(mode_name);
    agent_name = flags.Get("--agent", "dtmc");
    if (agent_name != "dtmc" && agent_name != "fsm") {
      throw UsageError("--agent must be 'dtmc' or 'fsm', got '" + agent_name + "'");
    }
    scene = wire::LoadServiceScene(options.config);
    seed = flags.GetUint("--seed", scene.agent.default_seed);
    quiet = flags.has("--quiet");
    record_only = flags.has("--record-only");
    standby = flags.has("--standby");
    max_restarts = static_cast<int>(std::min<std::uint64_t>(100, flags.GetUint("--max-restarts", 3)));
    pin = flags.Get("--pin-cpus", mode == wire::Mode::kLockstep ? "auto" : "off");
    if (pin != "auto" && pin != "on" && pin != "off") {
      throw UsageError("--pin-cpus must be 'auto', 'on' or 'off', got '" + pin + "'");
    }
    if (record_only) pin = "off";
    // The launcher holds the host's request itself (below); the processes it starts need not.
    options.idle_cpu_polling = wire::ReadCpuIdle(flags, !record_only);
    for (const std::string& spec : flags.GetAll("--fault")) {
      planned_faults.push_back(wire::ParseFaultSpec(spec, scene.robots(), standby));
      if (!planned_faults.back().at_s) throw UsageError("--fault " + spec + ": caging-launch needs the time @T");
    }
    // A realtime mission's processes run on SCHED_RR unless told otherwise; the launcher itself (the recorder)
    // stays on the normal scheduler, behind them.
    if (mode == wire::Mode::kRealtime && !flags.has("--realtime-priority")) {
      options.realtime_priority = kDefaultRealtimePriority;
    }
    if (options.realtime_priority > 0 && mode != wire::Mode::kRealtime) {
      throw UsageError("--realtime-priority needs --mode realtime");
    }
    if ((standby || !planned_faults.empty()) && mode != wire::Mode::kRealtime) {
      throw UsageError("--standby and --fault need --mode realtime (a lockstep mission stops with any participant)");
    }
    if ((standby || !planned_faults.empty()) && record_only) {
      throw UsageError("--standby and --fault need the processes started here, not --record-only");
    }
    std::error_code error;
    std::filesystem::create_directories(std::filesystem::path(out_dir) / "logs", error);
    if (!error) std::filesystem::create_directories(std::filesystem::path(out_dir) / "state", error);
    if (error) throw UsageError("--out " + out_dir + ": cannot create the directory: " + error.message());
    common_args = {"--mode", mode_name, "--config", std::filesystem::absolute(options.config).string(), "--domain",
                   std::to_string(options.bus.domain), "--transport", options.bus.transport, "--profiles",
                   options.bus.profiles_file};
    if (options.realtime_priority > 0) {
      common_args.insert(common_args.end(), {"--realtime-priority", std::to_string(options.realtime_priority)});
    }
    if (!options.bus.discovery_server.empty()) {
      common_args.insert(common_args.end(), {"--discovery-server", options.bus.discovery_server});
    }
  } catch (const UsageError& e) {
    std::cerr << "caging-launch: " << e.what() << "\n" << kUsage;
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "caging-launch: " << e.what() << "\n";
    return 2;
  }

  const int n = scene.robots();
  const AgentKind agent = agent_name == "dtmc" ? AgentKind::kDtmc : AgentKind::kFsm;
  const std::filesystem::path out(out_dir);
  std::vector<Child> children;
  int exit_code = 0;
  try {
    std::optional<wire::IdleCpuPolling> idle_cpus_polling;
    if (options.idle_cpu_polling) idle_cpus_polling.emplace("caging-launch");
    const long long damon_sample_us = wire::DamonSampleIntervalUs();
    if (damon_sample_us > 0 && mode == wire::Mode::kRealtime) {
      std::cerr << "caging-launch: the kernel's DAMON memory monitor runs here (a kdamond, a sample every "
                << damon_sample_us / 1000 << " ms): on a kernel that does not preempt kernel code each sample may "
                << "hold a CPU for milliseconds, and the mission's latency tail will follow it (docs/distributed.md, "
                << "Realtime)\n";
    }
    // What earlier missions' kills left that something else still mapped then (a Discovery Server on this host maps
    // its clients' ports) and nothing maps now.
    RemoveSharedMemoryDebris();
    const std::vector<int> launcher_cpus = wire::AllowedCpus();
    CpuPlan cpu_plan;
    if (pin == "on") cpu_plan.allowed = launcher_cpus;
    if (pin == "auto") cpu_plan.allowed = PinnableCpus(launcher_cpus);
    const std::filesystem::path bin = std::filesystem::read_symlink("/proc/self/exe").parent_path();
    const bool supervised = mode == wire::Mode::kRealtime && !record_only;
    auto spawn = [&](const std::string& name, const std::string& binary, std::vector<std::string> args, int cpu_index) {
      args.insert(args.end(), common_args.begin(), common_args.end());
      if (const std::optional<int> cpu = cpu_plan.For(cpu_index)) {
        args.insert(args.end(), {"--cpu", std::to_string(*cpu)});
        // Each preemption is two more switches of the CPU. The robots woken by the command on the coordinator's CPU
        // preempted it one by one before it had delivered the command to the robots on the other CPU; the
        // environment's receiving thread, woken by a robot's state, preempted the coordinator writing its status.
        if (mode == wire::Mode::kLockstep) args.insert(args.end(), {"--scheduler", "batch"});
      }
      args.insert(args.end(), {"--stats", (out / "logs" / (name + ".json")).string()});
      // Every run starts from the scene: no state of an earlier run in DIR is resumed.
      const std::filesystem::path state = out / "state" / (name + ".state");
      std::filesystem::remove(state);
      if (supervised) args.insert(args.end(), {"--state-file", state.string()});
      const std::filesystem::path log = out / "logs" / (name + ".log");
      std::filesystem::remove(log);
      children.push_back(Spawn(name, (bin / binary).string(), args, log.string()));
      children.back().cpu_index = cpu_index;
    };
    if (!record_only) {
      const std::vector<std::string> agent_args = {"--agent", agent_name, "--seed", std::to_string(seed)};
      spawn("coordinator", "caging-coordinator", agent_args, 0);
      if (standby) {
        std::vector<std::string> args = agent_args;
        args.insert(args.end(), {"--id", "2", "--standby"});
        spawn("coordinator-2", "caging-coordinator", args, 1);
      }
      spawn("environment", "caging-environment", {}, 0);
      if (standby) spawn("environment-2", "caging-environment", {"--replica", "2", "--standby"}, 1);
      for (int i = 0; i < n; ++i) {
        std::vector<std::string> args = {"--id", std::to_string(i)};
        if (standby) args.insert(args.end(), {"--coordinator-id", "1,2"});
        spawn("robot-" + std::to_string(i), "caging-robot", args, 1 + i);
      }
    }
    // The recorder's CPU and scheduler are set before its bus is made, so that its Fast DDS threads get them too,
    // and after the processes are started, which would inherit its nice value and, unprivileged, could not lower
    // it again. In lockstep the recorder watches a tick and takes no part in it: at nice 0, as the robots of its CPU
    // are, its threads woken by a tick's status often ran before a robot woken earlier by the tick's command (3
    // robots: 158-169 us a tick against 127-142 at nice 5, interleaved; docs/distributed.md, Lockstep).
    if (const std::optional<int> cpu = cpu_plan.For(1)) {
      wire::PinToCpu(*cpu);
      if (mode == wire::Mode::kLockstep) wire::EnterObserverScheduling("caging-launch");
    }
    caging::dds::Bus bus("recorder", options.bus);
    caging::dds::Writer<msg::AnnouncePubSubType> announce(bus, wire::kAnnounceTopic, "announce");
    // Lockstep: the robots' states of a tick are those its measurement carries (the environment waits for every
    // robot's state of the tick). Realtime: those a measurement carries may be older than a robot's newest, and
    // the faults are read from each robot's own states, so they are read here too.
    std::optional<caging::dds::Reader<msg::RobotStatePubSubType>> states;
    if (mode == wire::Mode::kRealtime) states.emplace(bus, wire::kRobotStateTopic, "control");
    caging::dds::Reader<msg::TeamMeasurementPubSubType> measurements(bus, wire::kEnvironmentTopic, "control");
    caging::dds::Reader<msg::StepStatusPubSubType> status(bus, wire::kStatusTopic, "control");
    caging::dds::Writer<msg::FaultCommandPubSubType> fault_out(bus, wire::kFaultTopic, "control");
    FaultTracker faults(planned_faults, scene.dt_s);
    // The recording is made from what crosses the wire, as the log is.
    RunRecording recording(out_dir, scene, {options.config, agent, seed, "caging-launch"});
    // The faults' clock: wall-clock time since the mission's first period, which a realtime mission keeps to (the
    // periods nobody controlled are logged as held). Injection, detection and recovery are all read on it, as
    // they happen here; the tick of a status would put a takeover's back-filled periods at the wrong time.
    std::optional<std::chrono::steady_clock::time_point> mission_start;
    double mission_time = 0;
    bool mission_running = false;
    auto tick_clock = [&] {
      if (mission_start) mission_time = std::chrono::duration<double>(std::chrono::steady_clock::now() - *mission_start).count();
    };
    // When a sample stamped on this host's steady clock was sent, on the mission's clock: what the system knew
    // then, not when this loop got to it.
    auto sent_at = [&](std::uint64_t stamp_ns) {
      if (!mission_start || stamp_ns == 0) return mission_time;
      return (static_cast<double>(stamp_ns) -
              static_cast<double>(std::chrono::duration_cast<std::chrono::nanoseconds>(mission_start->time_since_epoch()).count())) *
             1e-9;
    };
    std::vector<std::pair<std::chrono::steady_clock::time_point, pid_t>> to_continue;  // frozen, until then
    long held_steps = 0;
    auto child_named = [&](const std::string& name) -> Child* {
      for (Child& c : children) {
        if (c.name == name) return &c;
      }
      return nullptr;
    };
    // Injects the faults that are due: signals from here, the others through the participants' fault hooks.
    auto inject_due_faults = [&] {
      for (size_t k : faults.Due(mission_running ? mission_time : -1.0)) {
        const wire::FaultSpec& f = faults.planned(k);
        Child* target = child_named(f.participant);
        if (wire::IsSignalFault(f)) {
          if (!target || target->exited || target->restart_at) continue;  // not running now: when it is
          const bool freeze = f.kind == ParticipantFault::kFreeze;
          kill(target->pid, freeze ? SIGSTOP : SIGKILL);
          if (freeze) {
            to_continue.emplace_back(std::chrono::steady_clock::now() +
                                         std::chrono::nanoseconds(static_cast<long long>(f.duration_s * 1e9)),
                                     target->pid);
          }
        } else {
          for (const std::string& who : wire::CommandAddressees(f)) {
            msg::FaultCommand command = wire::ToCommand(f, who, seed + k);
            fault_out.Write(command);
          }
        }
        faults.Injected(k, mission_time);
        recording.AddFault(ToFaultEvent(faults.reports().back(), static_cast<std::uint32_t>(faults.reports().size())));
        if (!quiet) std::fprintf(stderr, "caging-launch: t=%.2f s: injected %s\n", mission_time, f.text.c_str());
      }
      const auto now = std::chrono::steady_clock::now();
      for (auto it = to_continue.begin(); it != to_continue.end();) {
        if (now < it->first) {
          ++it;
          continue;
        }
        kill(it->second, SIGCONT);
        it = to_continue.erase(it);
      }
    };
    // Restarts a process that died, with backoff; false when it is out of restarts.
    auto supervise = [&](Child& dead) {
      if (!supervised || dead.restarts >= max_restarts) return false;
      if (WIFSIGNALED(dead.status)) {
        dead.killed_once = true;
        RemoveSharedMemoryDebris();  // what of a killed participant's files nobody maps
      }
      faults.Died(dead.name, mission_time, Describe(dead));
      const auto backoff = std::chrono::milliseconds(200) * (1 << dead.restarts);
      dead.restart_at = std::chrono::steady_clock::now() + backoff;
      if (!quiet) {
        std::fprintf(stderr, "caging-launch: t=%.2f s: %s; restarting it in %.1f s\n", mission_time,
                     Describe(dead).c_str(), std::chrono::duration<double>(backoff).count());
      }
      return true;
    };
    auto restart_due = [&] {
      for (Child& c : children) {
        if (!c.restart_at || std::chrono::steady_clock::now() < *c.restart_at) continue;
        std::vector<std::string> args = c.args;
        if (c.name.rfind("robot-", 0) == 0) args.insert(args.end(), {"--replaces", std::to_string(c.pid)});
        // A coordinator or an environment comes back as a standby when another one can lead; the one it follows
        // may be ahead.
        if ((c.name.rfind("coordinator", 0) == 0 || c.name.rfind("environment", 0) == 0) && standby &&
            std::find(args.begin(), args.end(), "--standby") == args.end()) {
          args.push_back("--standby");
        }
        Child again = Spawn(c.name, c.binary, args, c.log_path);
        again.args = c.args;
        again.restarts = c.restarts + 1;
        again.killed_once = c.killed_once;
        again.cpu_index = c.cpu_index;
        c = again;
        faults.Restarted(c.name, mission_time);
      }
    };

    MissionRecorder recorder(scene);
    StepLogWriter log(out_dir, n);
    std::map<std::uint64_t, Tick> ticks;
    std::uint64_t next = 0;  // the next tick whose record is written
    std::optional<msg::StepStatus> finished;
    TeamState team(n), next_team(n);
    ProximityTable proximity;
    proximity.Resize(n, static_cast<int>(scene.obstacles.size()));
    Eigen::VectorXd contact = Eigen::VectorXd::Zero(3 * n);
    StepRecord record;
    const auto start = std::chrono::steady_clock::now();
    const RobotinoModel model(scene.robot);
    const std::uint64_t progress_every = std::max<std::uint64_t>(1, std::llround(1.0 / scene.dt_s));

    auto complete_state = [&](const Tick& t) {
      return static_cast<int>(t.states.size()) == n && t.measurement;
    };
    auto team_of = [&](const Tick& t, TeamState* into) {
      for (const auto& [i, s] : t.states) wire::FromMessage(s, into);
    };
    auto observe_state = [&](const Tick& t, PhaseId phase) {
      team_of(t, &team);
      if (t.measurement) wire::FromMessage(*t.measurement, &proximity, &contact);
      recorder.ObserveState(team, wire::ObjectOf(*t.measurement), proximity, phase);
    };

    // The record of one period: the coordinator's account of it, the states at its start (`now`) and the torques
    // the robots applied over it (reported with the states of `after`).
    std::optional<PhaseId> last_phase;  // of the last record written
    std::optional<msg::StepStatus> last_recorded;  // the status of the last record written
    std::optional<std::tuple<std::uint32_t, std::uint32_t, std::uint64_t>> last_round;  // its measurement's
    // `observed`: the state the verdict observes at the period's end, every sample of it of one period (lockstep:
    // `after`; realtime: `now`, as the measurement of the robots' next states is not named yet).
    auto write_record = [&](const msg::StepStatus& status_message, const Tick& now, const Tick& after,
                            const Tick& observed) {
      wire::FromStatus(status_message, &record);
      last_recorded = status_message;
      record.time_s = static_cast<double>(status_message.tick()) * scene.dt_s;
      team_of(now, &team);
      const ObjectState object = wire::ObjectOf(*now.measurement);
      // The measurement of the period before again (replica, term, tick): nothing newer was measured for this one.
      const auto round = std::make_tuple(now.measurement->replica(), now.measurement->term(), now.measurement->tick());
      record.object_age = last_round == round ? record.object_age + 1 : 0;
      last_round = round;
      FillStateRecord(team, object, &record);
      for (const auto& [i, s] : after.states) {
        for (int k = 0; k < 3; ++k) record.wheel_torques(3 * i + k) = s.applied_wheel_torques()[k];
      }
      recorder.ObservePeriod(team, object, record.phase);
      CheckRecordFinite(record);
      log.Append(record);
      // A phase change shows as a record in another phase than the one before: a period's decision (its status's
      // next_phase) takes effect as the next period begins, and the waiting phase ends only there.
      if (last_phase && *last_phase != record.phase) recording.AddPhaseTransition(record.time_s, *last_phase, record.phase);
      last_phase = record.phase;
      recording.AddStep(record);
      if (!quiet && status_message.tick() % progress_every == 0) {
        std::fputs(ProgressLine(record, scene.object_goal).c_str(), stderr);
      }
      observe_state(observed, record.phase);
    };
    wire::LeadFilter environment_lead;         // the leading environment replica's samples only
    wire::LeadFilter coordinator_lead;         // the leading coordinator's statuses only
    std::uint64_t next_observed = 0;           // realtime: the next period whose status the faults are read from
    auto observe_realtime_status = [&](const msg::StepStatus& s) {
      if (s.tick() < next_observed) return;  // a coordinator that was away reporting a period again
      next_observed = s.tick() + 1;
      if (!mission_start) {
        mission_start = std::chrono::steady_clock::now() -
                        std::chrono::nanoseconds(static_cast<long long>(s.tick() * scene.dt_s * 1e9));
      }
      tick_clock();
      mission_running = true;
      faults.ObserveStatus(s, sent_at(s.stamp_ns()));
    };
    // Realtime: a period waits up to five periods after its status for the samples it names.
    PeriodMatcher periods(n, std::chrono::nanoseconds(static_cast<long long>(5 * scene.dt_s * 1e9)));
    wire::MissionCpuTime mission_cpu;            // from the first status to the end
    long incomplete_periods = 0;               // recorded with the newest seen for a sample that never came

    // A lockstep mission placed by --pin-cpus auto that slows down for good, other work having come onto a CPU it is
    // pinned to after the start: the CPUs are probed again, and every process is moved where the new plan places
    // it, or let run on any CPU where each is held.
    TickRateWatch rate_watch;
    const bool watch_rate = mode == wire::Mode::kLockstep && pin == "auto" && !record_only && !cpu_plan.allowed.empty();
    auto replan_cpus = [&](const TickRateWatch::Slowdown& slow) {
      std::cerr << "caging-launch: the mission slowed from " << std::lround(slow.fastest_ticks_per_s) << " to "
                << std::lround(slow.now_ticks_per_s) << " ticks a second by tick " << next
                << ": other work on a CPU it is pinned to? probing the CPUs again\n";
      const std::vector<int> before = cpu_plan.allowed;
      cpu_plan.allowed = PinnableCpus(launcher_cpus);  // says what it leaves out
      if (cpu_plan.allowed == before) {
        std::cerr << "caging-launch: no CPU is held by other work: the processes stay where they are\n";
        return;
      }
      auto cpus_for = [&](int index) {
        const std::optional<int> cpu = cpu_plan.For(index);
        return cpu ? std::vector<int>{*cpu} : launcher_cpus;
      };
      for (const Child& c : children) {
        if (!c.exited && !wire::MoveProcessTo(c.pid, cpus_for(c.cpu_index))) {
          std::cerr << "caging-launch: could not move " << c.name << " (" << std::strerror(errno) << ")\n";
        }
      }
      wire::MoveProcessTo(0, cpus_for(1));  // the recorder
    };

    bool observed_initial = false;
    std::optional<std::chrono::steady_clock::time_point> all_ended_at;
    // Since when the recorder has had no period to write, once the mission's end was heard.
    std::optional<std::pair<std::uint64_t, std::chrono::steady_clock::time_point>> after_the_end;
    std::string failure;
    // The coordinator and the environment start the mission once the recorder has announced itself and their
    // writers have matched its readers. It announces itself only once its readers have matched those writers too:
    // a reader drops what comes from a writer it has not matched yet, and a writer of the control profile does not
    // send it again once the mission has gone on (its history keeps the last 8 samples). So it lost the first
    // periods, and recorded none, in 2 of some 35 lockstep missions.
    bool announced = false;
    while (!wire::StopRequested()) {
      if (!announced && measurements.matched() > 0 && status.matched() > 0) {
        wire::Announce(announce, "recorder", "recorder", -1, scene.digest);
        announced = true;
      }
      bus.WaitUntil(
          [&] {
            bool reported = false;
            // Lockstep: by tick, which every process shares. Realtime: to the matcher, by arrival.
            const bool by_tick = mode == wire::Mode::kLockstep;
            if (states) {  // realtime
              for (auto& q = states->queue(); !q.empty(); q.pop_front()) {
                periods.Add(q.front());
                tick_clock();
                faults.ObserveRobotState(q.front(), sent_at(q.front().stamp_ns()));
              }
            }
            for (auto& q = measurements.queue(); !q.empty(); q.pop_front()) {
              if (wire::WhatIsWrong(q.front(), n, static_cast<int>(scene.obstacles.size()))) continue;
              if (!environment_lead.Accept(wire::LeadOf(q.front()))) continue;
              if (by_tick) {
                Tick& tick = ticks[q.front().tick()];
                tick.measurement = q.front();
                for (const msg::RobotState& s : q.front().states()) tick.states[static_cast<int>(s.robot_id())] = s;
              } else {
                periods.Add(q.front());
              }
              faults.ObserveMeasurement(q.front(), sent_at(q.front().stamp_ns()));
            }
            for (auto& q = status.queue(); !q.empty(); q.pop_front(), reported = true) {
              // A replaced coordinator reports on until it hears of its successor: its statuses, and an end of
              // the mission from it, are not the mission's.
              if (!coordinator_lead.Accept(wire::LeadOf(q.front()))) continue;
              mission_cpu.Start();
              if (q.front().finished()) {
                finished = q.front();
              } else if (by_tick) {
                ticks[q.front().tick()].status = q.front();
              } else {
                // Faults are read on arrival, in order with the robots' states; the record waits for its samples.
                observe_realtime_status(q.front());
                periods.Add(q.front(), std::chrono::steady_clock::now());
              }
            }
            // A period can be recorded when the coordinator reports it (its states came before): the loop sleeps
            // through the other samples of the period, and wakes at least every 10 ms to supervise (restarts and
            // faults are due on that clock).
            return reported || wire::StopRequested();
          },
          std::chrono::milliseconds(10));
      if (mode == wire::Mode::kLockstep) {
        if (!observed_initial && ticks.count(0) && complete_state(ticks[0])) {
          observe_state(ticks[0], PhaseId::kFormation);
          observed_initial = true;
        }
        // Record k needs its status and the states of k + 1 (the torques the robots applied over k).
        while (observed_initial && ticks.count(next) && ticks[next].status && ticks.count(next + 1) &&
               complete_state(ticks[next + 1])) {
          Tick& now = ticks[next];
          Tick& after = ticks[next + 1];
          write_record(*now.status, now, after, after);
          ticks.erase(next);
          ++next;
        }
        if (watch_rate && observed_initial) {
          if (const auto slow = rate_watch.Observe(std::chrono::steady_clock::now(), next)) replan_cpus(*slow);
        }
      } else {
        // Realtime: a period is recorded from the samples its status names (PeriodMatcher).
        if (!observed_initial && complete_state(periods.latest())) {
          observe_state(periods.latest(), PhaseId::kFormation);
          observed_initial = true;
        }
        while (observed_initial) {
          const std::optional<PeriodMatcher::Period> period = periods.Next(next, std::chrono::steady_clock::now());
          if (!period) break;
          const msg::StepStatus& s = period->status;
          if (s.held()) ++held_steps;
          if (!period->complete) ++incomplete_periods;
          write_record(s, period->now, period->after, period->now);
          next = s.tick() + 1;
        }
      }
      if (finished && next >= finished->tick()) {
        mission_cpu.Stop();
        break;
      }
      tick_clock();
      inject_due_faults();
      restart_due();
      if (Child* dead = Reap(children)) {
        if (supervise(*dead)) continue;
        failure = Describe(*dead) + " before the mission ended (see " + (out / "logs" / (dead->name + ".log")).string() + ")";
        break;
      }
      // Every process ended well but the recording did not reach the mission's end (a sample it needed never came):
      // said, not waited for forever.
      if (!children.empty() && std::all_of(children.begin(), children.end(), [](const Child& c) { return c.exited; })) {
        if (!all_ended_at) all_ended_at = std::chrono::steady_clock::now();
        if (std::chrono::steady_clock::now() - *all_ended_at > std::chrono::seconds(2)) {
          failure = "every process ended, but the recorder has periods up to " + std::to_string(next) +
                    " only (the mission's end was " + (finished ? "at " + std::to_string(finished->tick()) : "not heard") + ")";
          break;
        }
      }
      // The end was heard and no period has come for 2 s since: a sample the recorder needed was lost, and is no
      // longer in its writer's history (a lockstep tick does not wait for the recorder, so over a lossy link the
      // writer moves on). Said, not waited for forever: --record-only has no process of its own whose end tells.
      if (finished) {
        const auto now = std::chrono::steady_clock::now();
        if (!after_the_end || after_the_end->first != next) after_the_end.emplace(next, now);
        if (now - after_the_end->second > std::chrono::seconds(2)) {
          failure = "the mission ended at tick " + std::to_string(finished->tick()) + ", but the recorder has periods up to " +
                    std::to_string(next) + " only: a sample it needed never came (lost on the way, and gone from its writer's history)";
          break;
        }
      }
    }
    if (wire::StopRequested() && failure.empty()) failure = "interrupted";
    log.Close();
    StopAll(children, failure.empty() ? std::chrono::milliseconds(5000) : std::chrono::milliseconds(3000));
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

    MissionSummary summary;
    if (finished && next >= finished->tick()) {
      const Tick& last = mode == wire::Mode::kLockstep ? ticks[finished->tick()] : periods.latest();
      TeamState final_team(n);
      team_of(last, &final_team);
      summary = recorder.Summarize(wire::OutcomeFromStatus(*finished, agent, seed, scene.dt_s), final_team,
                                   last.measurement ? wire::ObjectOf(*last.measurement) : ObjectState{}, wall);
    } else {
      // The recording ends before the mission did: the verdict is of the periods recorded, and says so.
      // Of the run as far as it is known: to its end, or to the last period recorded (its phase entries so far).
      MissionOutcome outcome;
      if (finished) {
        outcome = wire::OutcomeFromStatus(*finished, agent, seed, scene.dt_s);
      } else if (last_recorded) {
        outcome = wire::OutcomeFromStatus(*last_recorded, agent, seed, scene.dt_s);
        outcome.steps = static_cast<long>(next);
        outcome.time_s = next * scene.dt_s;
      } else {
        outcome.agent = agent;
        outcome.seed = seed;
      }
      summary = recorder.SummarizeRecordedPart(outcome, n, static_cast<long>(next), wall);
    }
    summary.held_steps = held_steps;
    summary.faults = faults.reports();
    if (!failure.empty()) {
      summary.success = false;
      summary.failures.insert(summary.failures.begin(), failure);
      exit_code = 3;
    }
    for (const Child& c : children) {
      if (!(WIFEXITED(c.status) && WEXITSTATUS(c.status) == 0) && exit_code == 0) {
        summary.success = false;
        summary.failures.push_back(Describe(c));
        exit_code = 3;
      }
    }
    WriteSummary(out_dir, summary);
    // The recorder's own figures: periods recorded with the newest seen for a sample that never came.
    wire::WriteFigures((out / "logs" / "recorder.json").string(),
                       {{"periods", static_cast<double>(next)},
                        {"incomplete_periods", static_cast<double>(incomplete_periods)},
                        {"idle_cpu_polling", idle_cpus_polling && idle_cpus_polling->held() ? 1.0 : 0.0},
                        {"damon_sample_us", static_cast<double>(damon_sample_us)},
                        {"pinned_cpus", static_cast<double>(cpu_plan.allowed.size())},
                        {"mission_cpu_s", mission_cpu.seconds()}});
    if (finished && last_phase && static_cast<PhaseId>(finished->phase()) != *last_phase) {
      recording.AddPhaseTransition(static_cast<double>(finished->tick()) * scene.dt_s, *last_phase,
                                   static_cast<PhaseId>(finished->phase()));
    }
    for (size_t k = 0; k < summary.faults.size(); ++k) {  // as they ended: detection and recovery known now
      recording.AddFault(ToFaultEvent(summary.faults[k], static_cast<std::uint32_t>(k + 1)));
    }
    recording.Finish(summary);
    if (!quiet) {
      char object[64] = "object's distance to its goal not known";  // a recording that ended early
      if (std::isfinite(summary.final_object_error_m)) {
        std::snprintf(object, sizeof object, "object %.3f m from goal", summary.final_object_error_m);
      }
      std::fprintf(stderr, "%s: %s in %.2f s simulated (%ld steps, %.3f s wall, %.0f ticks/s); %s\n",
                   scene.name.c_str(), summary.success ? "SUCCESS" : "FAILURE", summary.sim_time_s, summary.steps,
                   wall, summary.steps / std::max(wall, 1e-9), object);
      for (const std::string& f : summary.failures) std::fprintf(stderr, "  failure: %s\n", f.c_str());
    }
    if (exit_code == 0) exit_code = summary.success ? 0 : 1;
  } catch (const std::exception& e) {
    std::cerr << "caging-launch: " << e.what() << "\n";
    StopAll(children, std::chrono::milliseconds(3000));
    exit_code = 3;
  }
  // A participant killed during the mission left its shared-memory files, which the others (this process's own
  // participant the last) kept mapped: with every participant gone they are debris.
  if (std::any_of(children.begin(), children.end(), [](const Child& c) { return c.killed_once; })) {
    RemoveSharedMemoryDebris();
  }
  return exit_code;
}
