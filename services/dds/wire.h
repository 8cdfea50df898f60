// What every Fast DDS process of the mission shares around its node (the messages themselves and their
// conversions: wire/messages.h; the scheduling of its threads and the host's probes: scheduling.h): stop signals,
// the flags every process takes, announcing itself and telling who reads what it writes, its wall-clock period, its
// fault hook and its figures.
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
#include "scheduling.h"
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


// The flags every process of the mission takes (ServiceFlags: the bus's, --config, --mode, --stats and the
// scheduling's), read and checked. Throws UsageError.
struct ServiceOptions : SchedulingOptions {
  std::string config;
  dds::BusOptions bus;
  std::string stats_file;  // where the process writes its figures at exit (JSON), empty: nowhere
};
std::vector<Flag> ServiceFlags();
// A program's own flags after every service's.
std::vector<Flag> WithServiceFlags(std::vector<Flag> own);
ServiceOptions ReadServiceOptions(const CommandLine& flags);
// --cpu-idle poll|halt, absent: default_poll; anything else is a UsageError naming the flag.
bool ReadCpuIdle(const CommandLine& flags, bool default_poll);
// Only the bus flags (--domain, --transport, --discovery-server, --profiles): for the tools that load no scene.
std::vector<Flag> BusFlags();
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
