// What every Fast DDS process of the mission shares around its node (the messages themselves and their
// conversions: wire/messages.h): stop signals, the flags every process takes, announcing itself and telling who
// reads what it writes, the scheduling of its threads, the host's probes, its wall-clock period, its fault hook and
// its figures.
#pragma once

#include <sys/types.h>

#include <chrono>
#include <cstdint>
#include <limits>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "bus.h"
#include "dds_transport.h"
#include "caging/io/command_line.h"
#include "caging/messagesPubSubTypes.h"
#include "caging/mission/mission_types.h"
#include "caging/model/obstacles.h"
#include "caging/scene/scene.h"
#include "caging/model/team_state.h"
#include "replication/lead.h"
#include "replication/participant.h"
#include "replication/state_file.h"
#include "wire/messages.h"

namespace caging::wire {


// SIGINT and SIGTERM ask a service to stop: its loops look at StopRequested() and end cleanly, so that its
// participant leaves the bus and its shared memory properly. A process caging-launch started (it finds the
// launcher's pid in kLauncherPidVariable) is sent SIGTERM by the kernel when the launcher dies, however it died;
// on its way out it then removes the shared-memory files no process maps (the launcher's own), so that the last
// of them to end leaves nothing behind.
void InstallStopSignals();
inline const char* kLauncherPidVariable = "CAGING_LAUNCHER_PID";
// Whether this process was started by a caging-launch that has since ended.
bool LauncherGone();
bool StopRequested();

// How long a service waits for its peers to appear, and for one lockstep period's inputs.
constexpr auto kStartTimeout = std::chrono::seconds(120);
constexpr auto kStepTimeout = std::chrono::seconds(10);


// Flags every process takes: --config FILE --domain D --transport shm|udp --discovery-server IP:PORT
// --profiles FILE --stats FILE --realtime-priority P --cpu K. Throws UsageError.
struct ServiceOptions {
  std::string config;
  dds::BusOptions bus;
  std::string stats_file;  // where the process writes its figures at exit (JSON), empty: nowhere
  int realtime_priority = 0;  // SCHED_RR priority in [1, 99] for a realtime mission, 0: the normal scheduler
  int cpu = -1;               // the one CPU every thread of the process runs on, -1: wherever the kernel puts them
  // --scheduler batch: SCHED_BATCH, whose threads, woken, do not preempt the one running on their CPU (a lockstep
  // robot woken by the command lets the coordinator finish delivering it to the other robots first; the
  // environment woken by a robot's state lets it finish writing its status).
  bool batch = false;
  // --cpu-idle poll: this process keeps the host's idle CPUs polling while it runs (IdleCpuPolling).
  bool idle_cpu_polling = false;
};
std::vector<std::string> ServiceValueFlags();
ServiceOptions ReadServiceOptions(const CommandLine& flags);
// --cpu-idle poll|halt, absent: default_poll; anything else is a UsageError naming the flag.
bool ReadCpuIdle(const CommandLine& flags, bool default_poll);
// Only the bus flags (--domain, --transport, --discovery-server, --profiles): for the tools that load no scene.
std::vector<std::string> BusValueFlags();
dds::BusOptions ReadBusOptions(const CommandLine& flags);
// "1,2,3" as a set of ids; throws UsageError naming the flag.
std::set<std::uint32_t> ParseIdList(const std::string& flag, const std::string& text);
// The scene, refused if the messages cannot carry it.
Scene LoadServiceScene(const std::string& path);

// The wall-clock time this process first asked (taken once, at its first call).
std::uint64_t ProcessStartUnixNs();

// Says who this process is (its name, role and robot id as replication::ParticipantId makes them), with its scene.
void Announce(dds::Writer<msg::AnnouncePubSubType>& writer, const replication::ParticipantId& who,
              std::uint64_t digest);

// The participants that announced themselves (the newest process of each name: a restarted one replaces the one
// before), to tell whether those a writer waits for read what it sends. Counting a writer's matched readers would
// take a monitor's reader for a robot's or the environment's.
class Participants {
 public:
  void Add(const msg::Announce& announcement);
  // Whether `writer` has matched a reader of every robot 0 .. robots-1.
  template <class PubSubType>
  bool EveryRobotMatchedBy(const dds::Writer<PubSubType>& writer, int robots) const {
    for (int i = 0; i < robots; ++i) {
      const auto it = by_name_.find(replication::ParticipantId::Robot(i).Name());
      if (it == by_name_.end() || !writer.MatchedReaderOf(it->second.prefix)) return false;
    }
    return true;
  }
  // Whether `writer` has matched a reader of a participant in `role`.
  template <class PubSubType>
  bool SomeMatchedBy(const dds::Writer<PubSubType>& writer, replication::Role role) const {
    for (const auto& [name, known] : by_name_) {
      if (known.role == role && writer.MatchedReaderOf(known.prefix)) return true;
    }
    return false;
  }

 private:
  struct Known {
    std::optional<replication::Role> role;
    eprosima::fastrtps::rtps::GuidPrefix_t prefix;
    std::uint64_t started_unix_ns = 0;
  };
  std::map<std::string, Known> by_name_;
};

// Whether `writer` has matched a reader of its own participant's.
template <class PubSubType>
bool MatchedHere(const dds::Writer<PubSubType>& writer) {
  return writer.MatchedReaderOf(writer.raw()->get_publisher()->get_participant()->guid().guidPrefix);
}





// Applies the scheduling the flags ask for to this process: its calling thread, and every thread it starts
// afterwards (call it before the Bus, whose Fast DDS threads deliver the samples).
//
// --cpu K pins the process to CPU K. On a host with fewer cores than processes, the hand-off of a sample from
// Fast DDS's receiving thread to the process's loop, and from one process to the next, costs least when the thread
// woken is on the core of the thread that wakes it: waking an idle core is the dearest part of a delivery on a
// virtual machine (docs/distributed.md, Lockstep). caging-launch pins a lockstep mission's processes (its CpuPlan).
// A CPU the process may not use is a UsageError.
//
// --realtime-priority P puts the process on the SCHED_RR scheduler at the priority asked for, so that a period's work
// is not queued behind other processes of the host. Round-robin, not SCHED_FIFO: Fast DDS 2.9's flow-controller
// thread busy-waits for a writer's mutex (FlowControllerImpl::run). Under SCHED_FIFO, a spinner and the mutex's
// holder at the same priority never take turns, and two spinners in two processes can hold both cores for good (a
// 12-robot realtime launch starved the host so for minutes). Under SCHED_RR a thread
// that uses up its time slice (100 ms by default) without blocking is put behind the others of its priority, so the
// holder runs and the spin ends; the control loops block every period and never use up a slice.
// Realtime missions only: a lockstep process computes all the time and would starve the host, so a priority with
// lockstep is a UsageError. Where the system refuses (no CAP_SYS_NICE, no rtprio limit), it says so on stderr and
// the process runs on the normal scheduler. The figures report what the process ran at.
//
// --cpu-idle poll holds an IdleCpuPolling for the rest of the process's life (caging-launch holds one itself for a
// mission on its host; a process started by hand on another host takes the flag).
void EnterScheduling(Mode mode, const ServiceOptions& options, const std::string& who);
// --cpu's part of it alone (the launcher pins its recorder so); throws UsageError naming --cpu.
void PinToCpu(int cpu);
// SCHED_BATCH at nice kObserverNice for the calling thread and the threads it starts from then on: a process that
// watches a lockstep tick and has no part in it (the launcher's recorder). Woken with a process of the tick, it
// runs after it; it still gets a share of its CPU on a busy host. A thread may always raise its nice value, but
// unprivileged never lower it again, and a forked child inherits it: start the processes first. Where the system
// refuses, it says so on stderr and the process runs on.
constexpr int kObserverNice = 5;
void EnterObserverScheduling(const std::string& who);

// The CPUs a thread (0: the calling one) may run on, in order; empty if it is gone.
std::vector<int> AllowedCpus(pid_t thread = 0);
// Every thread of process `pid` (0: this one) allowed on `cpus` only: how the launcher moves a running lockstep
// mission off a CPU that other work took after its start. A thread started meanwhile has its creator's. False if
// some thread could not be moved (the process gone: true).
bool MoveProcessTo(pid_t pid, const std::vector<int>& cpus);
// The CPU every thread of this process is pinned to, or -1 (the figures report it).
int PinnedCpu();

// The share of its time that a thread moved to each of `cpus` on SCHED_BATCH, waking every millisecond for
// `window` from its start, spent waiting to run there (once moved, and each time woken): what a pinned lockstep
// process would meet there. A woken batch thread waits for the one running on its CPU to block or use up its time
// slice. On a CPU that a process computing without a break holds, the probe waits most of the time (its share near
// the slice over the slice and the sleep); beside processes that block soon (another mission), or SCHED_IDLE
// work, which it preempts, only for the CPU to wake. A CPU this thread may not run on is left out.
std::map<int, double> BatchWaitShares(const std::vector<int>& cpus, std::chrono::milliseconds window);

// The kernel's cpuidle driver (as /sys/devices/system/cpu/cpuidle/current_driver names it: "haltpoll", "none"),
// or "" where it cannot be read.
std::string CpuIdleDriver(const std::string& file = "/sys/devices/system/cpu/cpuidle/current_driver");

// The sample interval, in microseconds, of the kernel's DAMON memory monitor where it runs (a kdamond under
// ADMIN, /sys/kernel/mm/damon/admin: kdamonds/K/state "on", each context's monitoring_attrs/intervals/sample_us;
// the shortest of those), or 0 where none runs or none can be read. This project's virtual machines run one for
// proactive reclaim, sampling every 500 ms, on a kernel that does not preempt kernel code: each sample held a CPU
// for milliseconds, and the latency tail of a 12-robot realtime mission was those samples (docs/distributed.md,
// Realtime). The launcher says so and reports it in its figures.
long long DamonSampleIntervalUs(const std::string& admin = "/sys/kernel/mm/damon/admin");

// While it lives, the host's idle CPUs poll for work instead of halting: a CPU latency request of 0 us to the
// kernel's PM QoS (/dev/cpu_dma_latency, as cyclictest makes one). On a virtual machine a halted CPU is woken by
// the hypervisor, and every delivery that wakes an idle CPU paid for it: a one-to-one Fast DDS round trip took
// 101-108 us with the CPUs halting and 37-51 us with them polling, a 3-robot lockstep tick 185-202 us against
// 117-133 (docs/distributed.md, Idle CPUs). The cost: an idle CPU spins, on a shared host at the expense of
// others' time. The kernel drops the request when the file is closed, at the process's end too, however it ends,
// so a killed holder leaves nothing behind. Where the system refuses (not root), or where the request would change
// nothing (a kernel without a cpuidle driver: CpuIdleDriver() "none"), it says so on stderr, holds nothing, and the
// host's idle states stay as they were.
class IdleCpuPolling {
 public:
  explicit IdleCpuPolling(const std::string& who);
  ~IdleCpuPolling();
  IdleCpuPolling(const IdleCpuPolling&) = delete;
  IdleCpuPolling& operator=(const IdleCpuPolling&) = delete;
  bool held() const { return fd_ >= 0; }

 private:
  int fd_ = -1;
};

// The CPU time a process spends on the mission, every thread of it (Fast DDS's too), user and system: from Start()
// (its first period; later calls do nothing) to Stop() (its end; until then, to now). The figures report it as
// mission_cpu_s: summed over the processes and divided by the ticks and the CPUs, the least a tick can take.
class MissionCpuTime {
 public:
  void Start();
  void Stop();
  double seconds() const;

 private:
  std::optional<double> start_s_, stop_s_;
};

// A wall-clock period: Wait() sleeps until the next period boundary (multiples of dt of the steady clock, so that
// the processes of one host tick together), counting the periods it was called more than half a period late for.
class Period {
 public:
  explicit Period(double dt_s);
  // What arrives meanwhile waits in the readers' queues, stamped with its arrival (dds::Reader::Received): whether
  // a sample came before or after a boundary is told by its stamp, not by when the process takes it in. One that
  // came before belongs to the period before, however late it is, and the process's own wake-up on the boundary
  // may come after the first samples of the new period.
  void Wait();
  // The boundary the current period began on.
  std::chrono::steady_clock::time_point start() const { return next_; }
  std::chrono::steady_clock::time_point next() const { return next_ + dt_; }
  // The point `fraction` of the way through the period after now: when the environment and the coordinator stop
  // waiting for fresh inputs (robots publish on the boundaries), so that their deadline never races the robots'
  // next states.
  std::chrono::steady_clock::time_point NextAt(double fraction) const;
  long overruns() const { return overruns_; }

 private:
  std::chrono::steady_clock::time_point next_;
  std::chrono::nanoseconds dt_;
  long overruns_ = 0;
};

// Median and 99th percentile of a sample (sorted in place); 0 when empty.
std::pair<double, double> MedianAndP99(std::vector<double>* values);



// The fault hook every participant carries: it reads the fault commands addressed to it (FaultCommand on
// kFaultTopic) and applies a delay to everything it publishes for the given duration. Measurement faults (drop,
// stale) are handed to the coordinator, which applies them to what it sees.
class FaultHook {
 public:
  FaultHook(dds::Bus& bus, const std::string& participant);
  // Once per period, outside the bus's lock.
  void Poll(std::vector<msg::FaultCommand>* measurement_faults = nullptr);

 private:
  dds::Bus& bus_;
  std::string participant_;
  dds::Reader<msg::FaultCommandPubSubType> commands_;
  std::optional<std::chrono::steady_clock::time_point> delay_ends_;
};

// Writes a flat JSON object of named figures to path (atomically), with the SCHED_RR priority the process ran at
// ("realtime_priority", 0 for the normal scheduler); does nothing for an empty path.
void WriteFigures(const std::string& path, const std::vector<std::pair<std::string, double>>& figures);

}  // namespace caging::wire
