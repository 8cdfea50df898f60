// caging-launch: the distributed mission on this host. It starts the coordinator, the environment and one robot
// process per robot of the scene, records the mission from the wire (a recorder participant of its own), shows
// progress, and writes the same summary.json and steps.csv as caging-sim, plus every process's figures.
//
//   caging-launch --config FILE --out DIR [--mode lockstep|realtime] [--agent dtmc|fsm|dtmc-recovering]
//                 [--seed N] [--domain D] [--transport shm|udp] [--discovery-server IP:PORT] [--profiles FILE]
//                 [--quiet] [--record-only]
//                 [--standby] [--fault SPEC]... [--max-restarts N] [--realtime-priority P]
//                 [--pin-cpus auto|on|off] [--cpu-idle poll|halt]
//
// Realtime missions run the coordinator, the environment and the robots on SCHED_RR at priority P (default 20;
// 0 for the normal scheduler), where the system allows it.
// --pin-cpus on pins every process to one CPU of those the launcher may run on (CpuPlan; wire::EnterScheduling says
// why); auto (the default in lockstep) leaves out those that other work holds when it starts (PinnableCpus), and pins
// nothing where that leaves none; where the mission then slows down for good (TickRateWatch), it probes the CPUs again
// and moves every process as that finds them, and a CPU left out is taken back once it is free (probed every second).
// Realtime missions are not pinned unless asked: their processes wake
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
// Ctrl-C, or a process dying that cannot be restarted (lockstep, or out of restarts), stops every process. Exit
// code: 0 the mission succeeded, 1 it failed, 2 bad input (nothing written), 3 a process failed or the run was
// interrupted.
#include <signal.h>
#include <sys/wait.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <iterator>
#include <iostream>
#include <map>
#include <memory>
#include <optional>
#include <tuple>

#include "caging/io/run_output.h"
#include "child_processes.h"
#include "fault_tracker.h"
#include "faults.h"
#include "mission_clock.h"
#include "nodes/recorder_node.h"
#include "tick_rate_watch.h"
#include "wire.h"

namespace {

using namespace caging;
using namespace caging::launch;

// The SCHED_RR priority of a realtime mission's processes: above every normal process, well below the kernel's
// own threads (50 and up on a PREEMPT_RT kernel).
constexpr int kDefaultRealtimePriority = 20;

// Every service's flags but --cpu (the launcher places its processes: --pin-cpus), and its own.
std::vector<Flag> LaunchFlags() {
  std::vector<Flag> flags = wire::WithServiceFlags(
      {{"--out", "DIR", "where summary.json, steps.csv, run.mcap and every process's log and figures go"},
       {"--agent", "NAME", "the decision agent: " + AgentNames() + " (default dtmc)"},
       {"--seed", "N", "the agent's seed (default: the scene's)"},
       {"--quiet", "", "no progress lines"},
       {"--record-only", "", "start no process: record a mission started by hand (across hosts)"},
       {"--standby", "", "hot standbys of the coordinator and the environment (realtime)"},
       {"--fault", "SPEC", "inject a fault at a mission time, KIND:PARTICIPANT@T[+D][=V] (realtime; "
                           "docs/faults.md)", true},
       {"--max-restarts", "N", "restarts of a process that dies, realtime (default 3)"},
       {"--pin-cpus", "auto|on|off", "pin every process to one CPU (default auto in lockstep, off in realtime)"}});
  // It places and schedules its processes itself, and writes its figures into DIR/logs.
  for (const char* placed : {"--cpu", "--scheduler", "--stats"}) {
    flags.erase(std::find_if(flags.begin(), flags.end(), [&](const Flag& f) { return f.name == placed; }));
  }
  for (Flag& f : flags) {
    if (f.name == "--realtime-priority") {
      f.help = "its processes on SCHED_RR at priority P, 0..99, realtime only (default 20; 0: the normal scheduler)";
    }
    if (f.name == "--cpu-idle") {
      f.help = "keep the host's idle CPUs polling while the mission runs (default poll; halt with --record-only)";
    }
  }
  return flags;
}

// What the command line asks for, checked.
struct LaunchOptions {
  wire::ServiceOptions service;
  Scene scene;
  std::string out_dir, mode_name;
  AgentKind agent = AgentKind::kDtmc;
  wire::Mode mode = wire::Mode::kLockstep;
  std::uint64_t seed = 0;
  bool quiet = false;
  bool record_only = false;  // the processes run elsewhere (other hosts): only record
  bool standby = false;
  int max_restarts = 3;
  std::vector<wire::FaultSpec> planned_faults;
  std::string pin;  // --pin-cpus: auto, on or off
  // What every process started here is given: the mode, the config, the bus, the scheduling.
  std::vector<std::string> common_args;

  bool supervised() const { return mode == wire::Mode::kRealtime && !record_only; }
};

// Reads and checks the command line (a UsageError says what is wrong), and makes DIR/logs and DIR/state. Nothing
// for --help.
std::optional<LaunchOptions> ParseLaunchOptions(int argc, char** argv) {
  const CommandLine flags("caging-launch", "The distributed mission on this host, recorded from the wire.", argc,
                          argv, LaunchFlags());
  if (flags.help_asked()) {
    std::cout << flags.help();
    return std::nullopt;
  }
  LaunchOptions o;
  o.service = wire::ReadServiceOptions(flags);
  o.out_dir = flags.Required("--out");
  o.mode_name = flags.Get("--mode", "lockstep");
  o.mode = wire::ParseMode(o.mode_name);
  o.agent = flags.GetAgent("--agent", AgentKind::kDtmc);
  o.scene = wire::LoadServiceScene(o.service.config);
  o.seed = flags.GetUint("--seed", o.scene.agent.default_seed);
  o.quiet = flags.has("--quiet");
  o.record_only = flags.has("--record-only");
  o.standby = flags.has("--standby");
  o.max_restarts = static_cast<int>(std::min<std::uint64_t>(100, flags.GetUint("--max-restarts", 3)));
  o.pin = flags.Get("--pin-cpus", o.mode == wire::Mode::kLockstep ? "auto" : "off");
  if (o.pin != "auto" && o.pin != "on" && o.pin != "off") {
    throw UsageError("--pin-cpus must be 'auto', 'on' or 'off', got '" + o.pin + "'");
  }
  if (o.record_only) o.pin = "off";
  // The launcher holds the host's request itself (Launch); the processes it starts need not.
  o.service.idle_cpu_polling = wire::ReadCpuIdle(flags, !o.record_only);
  for (const std::string& spec : flags.GetAll("--fault")) {
    o.planned_faults.push_back(wire::ParseFaultSpec(spec, o.scene.robots(), o.standby));
    if (!o.planned_faults.back().at_s) throw UsageError("--fault " + spec + ": caging-launch needs the time @T");
  }
  // A realtime mission's processes run on SCHED_RR unless told otherwise; the launcher itself (the recorder)
  // stays on the normal scheduler, behind them.
  if (o.mode == wire::Mode::kRealtime && !flags.has("--realtime-priority")) {
    o.service.realtime_priority = kDefaultRealtimePriority;
  }
  if (o.service.realtime_priority > 0 && o.mode != wire::Mode::kRealtime) {
    throw UsageError("--realtime-priority needs --mode realtime");
  }
  if ((o.standby || !o.planned_faults.empty()) && o.mode != wire::Mode::kRealtime) {
    throw UsageError("--standby and --fault need --mode realtime (a lockstep mission stops with any participant)");
  }
  if ((o.standby || !o.planned_faults.empty()) && o.record_only) {
    throw UsageError("--standby and --fault need the processes started here, not --record-only");
  }
  std::error_code error;
  std::filesystem::create_directories(std::filesystem::path(o.out_dir) / "logs", error);
  if (!error) std::filesystem::create_directories(std::filesystem::path(o.out_dir) / "state", error);
  if (error) throw UsageError("--out " + o.out_dir + ": cannot create the directory: " + error.message());
  const caging::dds::BusOptions& bus = o.service.bus;
  o.common_args = {"--mode", o.mode_name, "--config", std::filesystem::absolute(o.service.config).string(),
                   "--domain", std::to_string(bus.domain), "--transport", bus.transport, "--profiles",
                   bus.profiles_file};
  if (o.service.realtime_priority > 0) {
    o.common_args.insert(o.common_args.end(), {"--realtime-priority", std::to_string(o.service.realtime_priority)});
  }
  if (!bus.discovery_server.empty()) {
    o.common_args.insert(o.common_args.end(), {"--discovery-server", bus.discovery_server});
  }
  return o;
}

// The mission's processes on this host: where they run, started, restarted when they die (a supervised, realtime
// mission), and stopped.
class Team {
 public:
  explicit Team(const LaunchOptions& options) : o_(options) {}

  // Where the processes will run (--pin-cpus), and the recorder: said on stderr when some CPU is left out.
  void PlanCpus() {
    launcher_cpus_ = wire::AllowedCpus();
    if (o_.pin == "on") plan_.allowed = launcher_cpus_;
    if (o_.pin == "auto") plan_.allowed = PinnableCpus(launcher_cpus_);
  }
  const CpuPlan& plan() const { return plan_; }

  // The coordinator, the environment and a process per robot, and with --standby the standbys (none with
  // --record-only).
  void Start() {
    if (o_.record_only) return;
    using replication::ParticipantId;
    using replication::Role;
    const std::vector<std::string> agent_args = {"--agent", AgentName(o_.agent), "--seed", std::to_string(o_.seed)};
    SpawnChild(ParticipantId::Member(Role::kCoordinator, 1).Name(), "caging-coordinator", agent_args, 0);
    if (o_.standby) {
      std::vector<std::string> args = agent_args;
      args.insert(args.end(), {"--id", "2", "--standby"});
      SpawnChild(ParticipantId::Member(Role::kCoordinator, 2).Name(), "caging-coordinator", args, 1);
    }
    SpawnChild(ParticipantId::Member(Role::kEnvironment, 1).Name(), "caging-environment", {}, 0);
    if (o_.standby) {
      SpawnChild(ParticipantId::Member(Role::kEnvironment, 2).Name(), "caging-environment",
                 {"--replica", "2", "--standby"}, 1);
    }
    for (int i = 0; i < o_.scene.robots(); ++i) {
      std::vector<std::string> args = {"--id", std::to_string(i)};
      if (o_.standby) args.insert(args.end(), {"--coordinator-id", "1,2"});
      SpawnChild(ParticipantId::Robot(i).Name(), "caging-robot", args, 1 + i);
    }
  }

  Child* Named(const std::string& name) {
    for (Child& c : children_) {
      if (c.name == name) return &c;
    }
    return nullptr;
  }
  Child* ReapFailed() { return Reap(children_); }
  // Tells the tracker of the children the kernel reported stopped or continued since the last call.
  void ReportStops(FaultTracker& faults, double mission_time) {
    for (Child& c : children_) {
      if (!c.stop_changed) continue;
      c.stop_changed = false;
      if (c.stopped) {
        faults.Stopped(c.name, mission_time);
      } else {
        faults.Continued(c.name, mission_time);
      }
    }
  }
  bool AllEnded() const {
    return !children_.empty() &&
           std::all_of(children_.begin(), children_.end(), [](const Child& c) { return c.exited; });
  }

  // Schedules a restart of a process that died, with backoff; false when it is not to be restarted (not
  // supervised, or out of restarts).
  bool Supervise(Child& dead, FaultTracker& faults, double mission_time) {
    if (!o_.supervised() || dead.restarts >= o_.max_restarts) return false;
    if (WIFSIGNALED(dead.status)) {
      dead.killed_once = true;
      caging::dds::RemoveSharedMemoryDebris();  // what of a killed participant's files nobody maps
    }
    faults.Died(dead.name, mission_time, Describe(dead));
    const auto backoff = std::chrono::milliseconds(200) * (1 << dead.restarts);
    dead.restart_at = std::chrono::steady_clock::now() + backoff;
    if (!o_.quiet) {
      std::fprintf(stderr, "caging-launch: t=%.2f s: %s; restarting it in %.1f s\n", mission_time,
                   Describe(dead).c_str(), std::chrono::duration<double>(backoff).count());
    }
    return true;
  }

  void RestartDue(FaultTracker& faults, double mission_time) {
    for (Child& c : children_) {
      if (!c.restart_at || std::chrono::steady_clock::now() < *c.restart_at) continue;
      std::vector<std::string> args = c.args;
      const std::optional<replication::ParticipantId> id = replication::ParticipantId::Parse(c.name);
      if (id && id->role == replication::Role::kRobot) args.insert(args.end(), {"--replaces", std::to_string(c.pid)});
      // A coordinator or an environment comes back as a standby when another one can lead; the one it follows
      // may be ahead.
      if (id && id->replicated() && o_.standby &&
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
  }

  // Probes the CPUs again, with the mission running, and moves every process (and the recorder, this process)
  // where the new plan places it, or lets each run on any CPU where every one is held.
  void Replan() {
    const std::vector<int> before = plan_.allowed;
    plan_.allowed = PinnableCpus(launcher_cpus_);  // says what it leaves out
    if (plan_.allowed == before) {
      std::cerr << "caging-launch: no CPU is held by other work: the processes stay where they are\n";
      return;
    }
    MoveToThePlan();
  }

  // Whether the plan leaves out some CPU the launcher may use (other work held it when it was probed).
  bool LeavesCpusOut() const { return plan_.allowed.size() < launcher_cpus_.size(); }

  // Probes the CPUs left out again, quietly, and takes back those free now: every process is moved where the wider
  // plan places it. Only those: on the CPUs the mission was packed onto, its own processes keep a woken thread
  // waiting (a 12-robot mission on one CPU looked held to the probe).
  void TakeBackFreedCpus() {
    std::vector<int> left_out;
    std::set_difference(launcher_cpus_.begin(), launcher_cpus_.end(), plan_.allowed.begin(), plan_.allowed.end(),
                        std::back_inserter(left_out));
    const std::vector<int> freed = PinnableCpus(left_out, false);
    if (freed.empty()) return;
    std::vector<int> wider;
    std::set_union(plan_.allowed.begin(), plan_.allowed.end(), freed.begin(), freed.end(), std::back_inserter(wider));
    plan_.allowed = wider;
    std::cerr << "caging-launch: the CPUs left out are free again: the processes are pinned to CPU "
              << CpuList(plan_.allowed) << " now\n";
    MoveToThePlan();
  }

  void Stop(std::chrono::milliseconds grace) { StopAll(children_, grace); }

  // How the first process that did not end well ended ("robot-2 was killed by signal 9"), if one did not.
  std::optional<std::string> FirstFailure() const {
    for (const Child& c : children_) {
      if (!(WIFEXITED(c.status) && WEXITSTATUS(c.status) == 0)) return Describe(c);
    }
    return std::nullopt;
  }

  // A participant killed during the mission left its shared-memory files, which the others (the recorder's own
  // participant the last) kept mapped: with every participant gone they are debris.
  void RemoveWhatKillsLeft() const {
    if (std::any_of(children_.begin(), children_.end(), [](const Child& c) { return c.killed_once; })) {
      caging::dds::RemoveSharedMemoryDebris();
    }
  }

  // The recorder's place in the plan (CpuPlan): beside the robots, away from the coordinator and the environment.
  static constexpr int kRecorderCpuIndex = 1;

 private:
  // Moves every process where the plan places it, or lets it run on any of the launcher's CPUs where the plan pins
  // nothing.
  void MoveToThePlan() {
    auto cpus_for = [&](int index) {
      const std::optional<int> cpu = plan_.For(index);
      return cpu ? std::vector<int>{*cpu} : launcher_cpus_;
    };
    for (const Child& c : children_) {
      if (!c.exited && !wire::MoveProcessTo(c.pid, cpus_for(c.cpu_index))) {
        std::cerr << "caging-launch: could not move " << c.name << " (" << std::strerror(errno) << ")\n";
      }
    }
    wire::MoveProcessTo(0, cpus_for(kRecorderCpuIndex));
  }

  void SpawnChild(const std::string& name, const std::string& binary, std::vector<std::string> args, int cpu_index) {
    const std::filesystem::path out(o_.out_dir);
    args.insert(args.end(), o_.common_args.begin(), o_.common_args.end());
    if (const std::optional<int> cpu = plan_.For(cpu_index)) {
      args.insert(args.end(), {"--cpu", std::to_string(*cpu)});
      // Each preemption is two more switches of the CPU. The robots woken by the command on the coordinator's CPU
      // preempted it one by one before it had delivered the command to the robots on the other CPU; the
      // environment's receiving thread, woken by a robot's state, preempted the coordinator writing its status.
      if (o_.mode == wire::Mode::kLockstep) args.insert(args.end(), {"--scheduler", "batch"});
    }
    args.insert(args.end(), {"--stats", (out / "logs" / (name + ".json")).string()});
    // Every run starts from the scene: no state of an earlier run in DIR is resumed.
    const std::filesystem::path state = out / "state" / (name + ".state");
    std::filesystem::remove(state);
    if (o_.supervised()) args.insert(args.end(), {"--state-file", state.string()});
    const std::filesystem::path log = out / "logs" / (name + ".log");
    std::filesystem::remove(log);
    const std::filesystem::path bin = std::filesystem::read_symlink("/proc/self/exe").parent_path();
    children_.push_back(Spawn(name, (bin / binary).string(), args, log.string()));
    children_.back().cpu_index = cpu_index;
  }

  const LaunchOptions& o_;
  std::vector<int> launcher_cpus_;
  CpuPlan plan_;
  std::vector<Child> children_;
};

// The launcher's own participant, the recorder: it records the mission from what crosses the wire (the log, the
// MCAP recording, the verdict), shows its progress, supervises the team and injects the faults on the mission's
// clock, and writes the summary at the end.
class WireRecorder {
 public:
  // Made after the team has started, and after this process has taken its CPU and scheduler, so that Fast DDS's
  // threads get them too.
  WireRecorder(const LaunchOptions& options, Team& team, const wire::IdleCpuPolling* idle_cpus_polling,
               long long damon_sample_us)
      : o_(options),
        scene_(options.scene),
        n_(options.scene.robots()),
        out_(options.out_dir),
        team_(team),
        idle_cpus_polling_(idle_cpus_polling),
        damon_sample_us_(damon_sample_us),
        bus_(replication::ParticipantId{replication::Role::kRecorder, 0}.Name(), options.service.bus),
        announce_(bus_, wire::kAnnounceTopic, "announce"),
        // Lockstep: the robots' states of a tick are those its measurement carries (the environment waits for
        // every robot's state of the tick). Realtime: those a measurement carries may be older than a robot's
        // newest, and the faults are read from each robot's own states, so they are read here too.
        states_(options.mode == wire::Mode::kRealtime
                    ? std::make_unique<RobotStates>(bus_, wire::kRobotStateTopic, "control")
                    : nullptr),
        measurements_(bus_, wire::kEnvironmentTopic, "control"),
        status_(bus_, wire::kStatusTopic, "control"),
        fault_out_(bus_, wire::kFaultTopic, "control"),
        faults_(options.planned_faults, scene_.dt_s),
        // The recording is made from what crosses the wire, as the log is.
        node_(scene_, {options.out_dir, {options.service.config, options.agent, options.seed, "caging-launch"},
                       options.mode, !options.quiet}),
        mission_clock_(scene_.dt_s),
        start_(std::chrono::steady_clock::now()),
        watch_rate_(options.mode == wire::Mode::kLockstep && options.pin == "auto" && !options.record_only &&
                    !team.plan().allowed.empty()) {
    // The loop wakes when a status comes: a period is recorded once it is reported, and the states and
    // measurements it names came before it (RecordToTheEnd).
    std::lock_guard<std::mutex> lock(bus_.mutex());
    measurements_.WakeAfter(0);
    if (states_) states_->WakeAfter(0);
  }

  // Records the mission to its end, or until it cannot go on, and writes its summary: the launcher's exit code.
  int Run() {
    std::string failure;
    std::optional<NumericalFault> numerical;
    try {
      failure = RecordToTheEnd();
    } catch (const NumericalFault& e) {
      // As caging-sim stops at one: the mission cannot go on, and the verdict is of the state it arose in.
      numerical = e;
      failure = std::string("numerical fault: ") + e.what();
      std::cerr << "caging-launch: stopped: " << e.what() << "\n";
    }
    if (wire::StopRequested() && failure.empty()) failure = "interrupted";
    node_.CloseLog();
    team_.Stop(failure.empty() ? std::chrono::milliseconds(5000) : std::chrono::milliseconds(3000));
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
    MissionSummary summary = numerical ? node_.SummarizeAtFault(*numerical, o_.agent, o_.seed, wall, faults_.reports())
                                       : node_.Summarize(o_.agent, o_.seed, wall, faults_.reports());
    if (numerical) {
      node_.recording().AddFault(NumericalFaultEvent(*numerical, numerical->step() * scene_.dt_s, "caging-launch",
                                              static_cast<std::uint32_t>(summary.faults.size() + 1)));
    }
    int exit_code = 0;
    if (!failure.empty()) {
      summary.success = false;
      summary.failures.insert(summary.failures.begin(), failure);
      exit_code = 3;
    }
    if (const std::optional<std::string> ended_badly = team_.FirstFailure(); ended_badly && exit_code == 0) {
      summary.success = false;
      summary.failures.push_back(*ended_badly);
      exit_code = 3;
    }
    WriteSummary(o_.out_dir, summary);
    WriteFigures();
    node_.Finish(summary);
    if (!o_.quiet) PrintVerdict(summary, wall);
    return exit_code == 0 ? (summary.success ? 0 : 1) : exit_code;
  }

 private:
  // The loop: samples in, records out, and the team looked after, every 10 ms at least. Why it stopped early, or
  // nothing.
  std::string RecordToTheEnd() {
    while (!wire::StopRequested()) {
      AnnounceOnceMatched();
      // A period can be recorded when the coordinator reports it (its states came before): the loop sleeps
      // through the other samples of the period, and wakes at least every 10 ms to supervise (restarts and
      // faults are due on that clock).
      bus_.WaitUntil([&] { return TakeSamples() || wire::StopRequested(); }, std::chrono::milliseconds(10));
      node_.Record(std::chrono::steady_clock::now());
      WatchTheTickRate();
      if (node_.complete()) {
        mission_cpu_.Stop();
        return "";
      }
      TickClock();
      InjectDueFaults();
      team_.RestartDue(faults_, mission_time_);
      Child* dead = team_.ReapFailed();
      team_.ReportStops(faults_, mission_time_);
      if (dead) {
        if (team_.Supervise(*dead, faults_, mission_time_)) continue;
        return Describe(*dead) + " before the mission ended (see " + (out_ / "logs" / (dead->name + ".log")).string() +
               ")";
      }
      if (const std::optional<std::string> stalled = RecordingStalled()) return *stalled;
    }
    return "";
  }

  // The coordinator and the environment start the mission once the recorder has announced itself and their
  // writers have matched its readers. It announces itself only once its readers have matched those writers too:
  // a reader drops what comes from a writer it has not matched yet, and a writer of the control profile does not
  // send it again once the mission has gone on (its history keeps the last 8 samples): announced earlier, it
  // could lose the first periods and record none.
  void AnnounceOnceMatched() {
    if (announced_ || measurements_.matched() == 0 || status_.matched() == 0) return;
    wire::Announce(announce_, replication::ParticipantId{replication::Role::kRecorder, 0}, scene_.digest);
    announced_ = true;
  }

  // Under the bus's lock: hands the node what came, and the fault tracker what it watches. True when a status came.
  bool TakeSamples() {
    bool reported = false;
    if (states_) {  // realtime
      for (auto& q = states_->queue(); !q.empty(); q.pop_front()) {
        node_.Receive(q.front());
        TickClock();
        faults_.ObserveRobotState(q.front(), SentAt(q.front().stamp_ns()));
      }
    }
    for (auto& q = measurements_.queue(); !q.empty(); q.pop_front()) {
      if (node_.Receive(q.front())) faults_.ObserveMeasurement(q.front(), SentAt(q.front().stamp_ns()));
    }
    for (auto& q = status_.queue(); !q.empty(); q.pop_front(), reported = true) {
      const auto& s = q.front();
      if (!node_.Receive(s, s.arrived)) continue;
      mission_cpu_.Start();
      // Realtime: faults are read on arrival, in order with the robots' states; the record waits for its samples.
      if (!s.finished() && o_.mode == wire::Mode::kRealtime) ObserveRealtimeStatus(s);
    }
    return reported;
  }

  // A lockstep mission placed by --pin-cpus auto that slows down for good: other work came onto a CPU it is
  // pinned to after the start.
  void WatchTheTickRate() {
    if (!watch_rate_ || !node_.started()) return;
    const auto now = std::chrono::steady_clock::now();
    if (const auto slow = rate_watch_.Observe(now, node_.next())) {
      std::cerr << "caging-launch: the mission slowed from " << std::lround(slow->fastest_ticks_per_s) << " to "
                << std::lround(slow->now_ticks_per_s) << " ticks a second by tick " << node_.next()
                << ": other work on a CPU it is pinned to? probing the CPUs again\n";
      team_.Replan();
      last_cpu_probe_ = now;
    } else if (team_.LeavesCpusOut() && now - last_cpu_probe_ >= kFreedCpuProbeEvery) {
      team_.TakeBackFreedCpus();
      last_cpu_probe_ = now;
    }
  }

  // Every process ended well but the recording did not reach the mission's end, or the end was heard and no period
  // has come for 2 s since: said, not waited for forever.
  std::optional<std::string> RecordingStalled() {
    const auto now = std::chrono::steady_clock::now();
    // A sample the recorder needed never came.
    if (team_.AllEnded()) {
      if (!all_ended_at_) all_ended_at_ = now;
      if (now - *all_ended_at_ > std::chrono::seconds(2)) {
        return "every process ended, but the recorder has periods up to " + std::to_string(node_.next()) +
               " only (the mission's end was " + (node_.end() ? "at " + std::to_string(node_.end()->tick()) : "not heard") +
               ")";
      }
    }
    // A sample the recorder needed was lost, and is no longer in its writer's history (a lockstep tick does not
    // wait for the recorder, so over a lossy link the writer moves on). --record-only has no process of its own
    // whose end tells.
    if (node_.end()) {
      if (!after_the_end_ || after_the_end_->first != node_.next()) after_the_end_.emplace(node_.next(), now);
      if (now - after_the_end_->second > std::chrono::seconds(2)) {
        return "the mission ended at tick " + std::to_string(node_.end()->tick()) +
               ", but the recorder has periods up to " + std::to_string(node_.next()) +
               " only: a sample it needed never came (lost on the way, and gone from its writer's history)";
      }
    }
    return std::nullopt;
  }

  // Faults are read from the statuses as they come, on the clock the statuses start (MissionClock).
  void ObserveRealtimeStatus(const msg::StepStatus& s) {
    if (s.tick() < next_observed_) return;  // a coordinator that was away reporting a period again
    next_observed_ = s.tick() + 1;
    mission_clock_.ObserveStatus(s.tick(), std::chrono::steady_clock::now());
    TickClock();
    faults_.ObserveStatus(s, SentAt(s.stamp_ns()));
  }

  void TickClock() { mission_time_ = mission_clock_.At(std::chrono::steady_clock::now()); }
  // When a sample stamped on this host's steady clock was sent, on the mission's clock: what the system knew then,
  // not when this loop got to it.
  double SentAt(std::uint64_t stamp_ns) const { return mission_clock_.SentAt(stamp_ns).value_or(mission_time_); }

  // Injects the faults that are due: signals from here, the others through the participants' fault hooks; and
  // continues the frozen processes whose time is up.
  void InjectDueFaults() {
    for (size_t k : faults_.Due(mission_clock_.started() ? mission_time_ : -1.0)) {
      // "environment" and "coordinator" are the ones leading now (after a takeover, the replica that took over).
      wire::FaultSpec f = faults_.planned(k);
      f.participant = faults_.Leading(f.participant);
      Child* target = team_.Named(f.participant);
      if (wire::IsSignalFault(f)) {
        if (!target || target->exited || target->restart_at) continue;  // not running now: when it is
        const bool freeze = f.kind == ParticipantFault::kFreeze;
        kill(target->pid, freeze ? SIGSTOP : SIGKILL);
        if (freeze) {
          to_continue_.emplace_back(std::chrono::steady_clock::now() +
                                        std::chrono::nanoseconds(static_cast<long long>(f.duration_s * 1e9)),
                                    target->pid);
        }
      } else {
        for (const std::string& who : wire::CommandAddressees(f)) {
          msg::FaultCommand command = wire::ToCommand(f, who, o_.seed + k);
          fault_out_.Write(command);
        }
      }
      faults_.Injected(k, mission_time_, f.participant);
      node_.recording().AddFault(ToFaultEvent(faults_.reports().back(), static_cast<std::uint32_t>(faults_.reports().size())));
      if (!o_.quiet) std::fprintf(stderr, "caging-launch: t=%.2f s: injected %s\n", mission_time_, f.text.c_str());
    }
    const auto now = std::chrono::steady_clock::now();
    for (auto it = to_continue_.begin(); it != to_continue_.end();) {
      if (now < it->first) {
        ++it;
        continue;
      }
      kill(it->second, SIGCONT);
      it = to_continue_.erase(it);
    }
  }

  // The recorder's own figures: periods recorded with the newest seen for a sample that never came, and how the
  // host was.
  void WriteFigures() {
    wire::WriteFigures((out_ / "logs" / "recorder.json").string(),
                       {{"periods", static_cast<double>(node_.next())},
                        {"incomplete_periods", static_cast<double>(node_.incomplete_periods())},
                        {"idle_cpu_polling", idle_cpus_polling_ && idle_cpus_polling_->held() ? 1.0 : 0.0},
                        {"damon_sample_us", static_cast<double>(damon_sample_us_)},
                        {"pinned_cpus", static_cast<double>(team_.plan().allowed.size())},
                        {"mission_cpu_s", mission_cpu_.seconds()}});
  }

  void PrintVerdict(const MissionSummary& summary, double wall) const {
    char object[64] = "object's distance to its goal not known";  // a recording that ended early
    if (std::isfinite(summary.final_object_error_m)) {
      std::snprintf(object, sizeof object, "object %.3f m from goal", summary.final_object_error_m);
    }
    std::fprintf(stderr, "%s: %s in %.2f s simulated (%ld steps, %.3f s wall, %.0f ticks/s); %s\n",
                 scene_.name.c_str(), summary.success ? "SUCCESS" : "FAILURE", summary.sim_time_s, summary.steps, wall,
                 summary.steps / std::max(wall, 1e-9), object);
    for (const std::string& f : summary.failures) std::fprintf(stderr, "  failure: %s\n", f.c_str());
  }

  const LaunchOptions& o_;
  const Scene& scene_;
  const int n_;
  const std::filesystem::path out_;
  Team& team_;
  const wire::IdleCpuPolling* idle_cpus_polling_;
  const long long damon_sample_us_;

  caging::dds::Bus bus_;
  caging::dds::Writer<msg::AnnouncePubSubType> announce_;
  using RobotStates = caging::dds::Reader<msg::RobotStatePubSubType>;
  std::unique_ptr<RobotStates> states_;  // realtime only
  caging::dds::Reader<msg::TeamMeasurementPubSubType> measurements_;
  caging::dds::Reader<msg::StepStatusPubSubType> status_;
  caging::dds::Writer<msg::FaultCommandPubSubType> fault_out_;
  bool announced_ = false;

  FaultTracker faults_;
  nodes::RecorderNode node_;
  MissionClock mission_clock_;  // the faults'
  double mission_time_ = 0;     // on it, as of the last TickClock
  std::vector<std::pair<std::chrono::steady_clock::time_point, pid_t>> to_continue_;  // frozen, until then
  const std::chrono::steady_clock::time_point start_;
  std::uint64_t next_observed_ = 0;   // realtime: the next period whose status the faults are read from
  wire::MissionCpuTime mission_cpu_;  // from the first status to the end

  // A lockstep mission placed by --pin-cpus auto that slows down for good: the CPUs are probed again (Team::Replan).
  // One that leaves a CPU out: it is probed again every second, and taken back once free (Team::TakeBackFreedCpus).
  // A probe holds this loop for 0.1 s, which the recording makes up (it takes no part in a tick).
  TickRateWatch rate_watch_;
  const bool watch_rate_;
  static constexpr std::chrono::seconds kFreedCpuProbeEvery{1};
  std::chrono::steady_clock::time_point last_cpu_probe_ = std::chrono::steady_clock::now();

  std::optional<std::chrono::steady_clock::time_point> all_ended_at_;
  // Since when the recorder has had no period to write, once the mission's end was heard.
  std::optional<std::pair<std::uint64_t, std::chrono::steady_clock::time_point>> after_the_end_;
};

// Runs the mission: the host's settings said and held, the team started, the recorder to the end.
int Launch(const LaunchOptions& options) {
  Team team(options);
  int exit_code = 3;
  try {
    std::optional<wire::IdleCpuPolling> idle_cpus_polling;
    if (options.service.idle_cpu_polling) idle_cpus_polling.emplace("caging-launch");
    const long long damon_sample_us = wire::DamonSampleIntervalUs();
    if (damon_sample_us > 0 && options.mode == wire::Mode::kRealtime) {
      std::cerr << "caging-launch: the kernel's DAMON memory monitor runs here (a kdamond, a sample every "
                << damon_sample_us / 1000 << " ms): on a kernel that does not preempt kernel code each sample may "
                << "hold a CPU for milliseconds, and the mission's latency tail will follow it (docs/distributed.md, "
                << "Realtime)\n";
    }
    // What earlier missions' kills left that something else still mapped then (a Discovery Server on this host maps
    // its clients' ports) and nothing maps now.
    caging::dds::RemoveSharedMemoryDebris();
    team.PlanCpus();
    team.Start();
    // The recorder's CPU and scheduler are set before its bus is made, so that its Fast DDS threads get them too,
    // and after the processes are started, which would inherit its nice value and, unprivileged, could not lower
    // it again. In lockstep the recorder watches a tick and takes no part in it: at nice 0, as the robots of its CPU
    // are, its threads woken by a tick's status often ran before a robot woken earlier by the tick's command (3
    // robots: 158-169 us a tick against 127-142 at nice 5, interleaved; docs/distributed.md, Lockstep).
    if (const std::optional<int> cpu = team.plan().For(Team::kRecorderCpuIndex)) {
      wire::PinToCpu(*cpu);
      if (options.mode == wire::Mode::kLockstep) wire::EnterObserverScheduling("caging-launch");
    }
    WireRecorder recorder(options, team, idle_cpus_polling ? &*idle_cpus_polling : nullptr, damon_sample_us);
    exit_code = recorder.Run();
  } catch (const std::exception& e) {
    std::cerr << "caging-launch: " << e.what() << "\n";
    team.Stop(std::chrono::milliseconds(3000));
    exit_code = 3;
  }
  team.RemoveWhatKillsLeft();
  return exit_code;
}

}  // namespace

int main(int argc, char** argv) {
  wire::InstallStopSignals();
  std::optional<LaunchOptions> options;
  try {
    options = ParseLaunchOptions(argc, argv);
  } catch (const UsageError& e) {
    std::cerr << "caging-launch: " << e.what() << " (caging-launch --help lists the flags)\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "caging-launch: " << e.what() << "\n";
    return 2;
  }
  if (!options) return 0;  // --help
  return Launch(*options);
}
