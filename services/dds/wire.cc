#include "wire.h"

#include <fcntl.h>
#include <sched.h>
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <csignal>
#include <thread>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>

#include "caging/io/config.h"
#include "faults.h"

namespace caging::wire {

namespace {

volatile std::sig_atomic_t stop_requested = 0;
void OnStopSignal(int) { stop_requested = 1; }

}  // namespace

bool LauncherGone() {
  const char* launcher = std::getenv(kLauncherPidVariable);
  return launcher != nullptr && std::to_string(getppid()) != launcher;
}

void InstallStopSignals() {
  std::signal(SIGINT, OnStopSignal);
  std::signal(SIGTERM, OnStopSignal);
  if (std::getenv(kLauncherPidVariable) == nullptr) return;
  std::atexit([] {
    if (!LauncherGone()) return;
    std::cerr << "the launcher (pid " << std::getenv(kLauncherPidVariable)
              << ") is gone: stopped, and removed the shared memory no process maps\n";
    dds::RemoveSharedMemoryDebris();
  });
}

bool StopRequested() { return stop_requested != 0; }

std::vector<Flag> BusFlags() {
  return {{"--domain", "D", "the DDS domain, 0..232 (default 0)"},
          {"--transport", "shm|udp", "shared memory on one host, UDP across hosts (default shm)"},
          {"--discovery-server", "IP:PORT", "discover through a Fast DDS Discovery Server rather than multicast"},
          {"--profiles", "FILE", "the QoS profile file (default deploy/qos/caging_profiles.xml)"}};
}

std::vector<Flag> ServiceFlags() {
  std::vector<Flag> flags = BusFlags();
  flags.insert(flags.end(),
               {{"--config", "FILE", "the scene (config/*.textproto); every participant loads the same"},
                {"--mode", "lockstep|realtime", "a period when its inputs are in, or every dt of wall-clock time "
                                                "(default lockstep)"},
                {"--stats", "FILE", "where the process writes its figures at its end (JSON)"},
                {"--realtime-priority", "P", "SCHED_RR at priority P, 1..99, realtime only (default: the normal "
                                             "scheduler)"},
                {"--cpu", "K", "every thread of the process on CPU K"},
                {"--scheduler", "normal|batch", "SCHED_BATCH: woken, the process waits for the one running on "
                                                "its CPU (default normal)"},
                {"--cpu-idle", "poll|halt", "keep the host's idle CPUs polling while the process runs (default "
                                            "halt)"}});
  return flags;
}

std::vector<Flag> WithServiceFlags(std::vector<Flag> own) {
  std::vector<Flag> flags = ServiceFlags();
  flags.insert(flags.end(), own.begin(), own.end());
  return flags;
}

dds::BusOptions ReadBusOptions(const CommandLine& flags) {
  dds::BusOptions bus;
  const std::uint64_t domain = flags.GetUint("--domain", 0);
  if (domain > 232) throw UsageError("--domain must lie in [0, 232], got " + std::to_string(domain));
  bus.domain = static_cast<int>(domain);
  bus.transport = flags.Get("--transport", "shm");
  if (bus.transport != "shm" && bus.transport != "udp") {
    throw UsageError("--transport must be 'shm' or 'udp', got '" + bus.transport + "'");
  }
  bus.discovery_server = flags.Get("--discovery-server", "");
  bus.profiles_file = flags.Get("--profiles", dds::DefaultProfilesFile());
  return bus;
}

ServiceOptions ReadServiceOptions(const CommandLine& flags) {
  ServiceOptions options;
  options.config = flags.Required("--config");
  options.bus = ReadBusOptions(flags);
  options.stats_file = flags.Get("--stats", "");
  const std::uint64_t priority = flags.GetUint("--realtime-priority", 0);
  if (priority > 99) throw UsageError("--realtime-priority must lie in [0, 99], got " + std::to_string(priority));
  options.realtime_priority = static_cast<int>(priority);
  if (flags.has("--cpu")) {
    const std::uint64_t cpu = flags.GetUint("--cpu", 0);
    if (cpu >= CPU_SETSIZE) {
      throw UsageError("--cpu must lie in [0, " + std::to_string(CPU_SETSIZE - 1) + "], got " + std::to_string(cpu));
    }
    options.cpu = static_cast<int>(cpu);
  }
  const std::string scheduler = flags.Get("--scheduler", "normal");
  if (scheduler != "normal" && scheduler != "batch") {
    throw UsageError("--scheduler must be 'normal' or 'batch', got '" + scheduler + "'");
  }
  options.batch = scheduler == "batch";
  if (options.batch && options.realtime_priority > 0) {
    throw UsageError("--scheduler batch and --realtime-priority exclude each other");
  }
  options.idle_cpu_polling = ReadCpuIdle(flags, false);
  return options;
}

bool ReadCpuIdle(const CommandLine& flags, bool default_poll) {
  const std::string idle = flags.Get("--cpu-idle", default_poll ? "poll" : "halt");
  if (idle != "poll" && idle != "halt") throw UsageError("--cpu-idle must be 'poll' or 'halt', got '" + idle + "'");
  return idle == "poll";
}

std::set<std::uint32_t> ParseIdList(const std::string& flag, const std::string& text) {
  std::set<std::uint32_t> ids;
  size_t start = 0;
  for (;;) {
    const size_t comma = text.find(',', start);
    const std::string item = text.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    if (item.empty() || item.find_first_not_of("0123456789") != std::string::npos || item.size() > 9) {
      throw UsageError(flag + " must be a comma-separated list of ids, got '" + text + "'");
    }
    ids.insert(static_cast<std::uint32_t>(std::stoul(item)));
    if (comma == std::string::npos) return ids;
    start = comma + 1;
  }
}

Scene LoadServiceScene(const std::string& path) {
  Scene scene = LoadScene(path);
  if (scene.robots() > kMaxRobots) {
    throw ConfigError(path + ": the distributed system carries at most " + std::to_string(kMaxRobots) +
                      " robots, this scene has " + std::to_string(scene.robots()));
  }
  if (static_cast<int>(scene.obstacles.size()) > kMaxObstacles) {
    throw ConfigError(path + ": the distributed system carries at most " + std::to_string(kMaxObstacles) +
                      " obstacles, this scene has " + std::to_string(scene.obstacles.size()));
  }
  if (scene.robots() * static_cast<int>(scene.obstacles.size()) > kMaxProximities) {
    throw ConfigError(path + ": the distributed system measures at most " + std::to_string(kMaxProximities) +
                      " robot-obstacle pairs a period, this scene has " + std::to_string(scene.robots()) +
                      " robots and " + std::to_string(scene.obstacles.size()) + " obstacles");
  }
  return scene;
}

std::uint64_t ProcessStartUnixNs() {
  static const std::uint64_t started = static_cast<std::uint64_t>(
      std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch()).count());
  return started;
}

void Announce(dds::Writer<msg::AnnouncePubSubType>& writer, const replication::ParticipantId& who,
              std::uint64_t digest) {
  msg::Announce a;
  a.participant(who.Name());
  a.role(replication::RoleName(who.role));
  a.robot_id(who.robot());
  a.config_digest(digest);
  a.pid(static_cast<int32_t>(getpid()));
  a.started_unix_ns(ProcessStartUnixNs());
  const auto& prefix = writer.raw()->get_publisher()->get_participant()->guid().guidPrefix;
  std::copy(std::begin(prefix.value), std::end(prefix.value), a.guid_prefix().begin());
  writer.Write(a);
}

void Participants::Add(const msg::Announce& a) {
  Known& known = by_name_[a.participant().to_string()];
  if (a.started_unix_ns() < known.started_unix_ns) return;
  known.started_unix_ns = a.started_unix_ns();
  known.role = replication::RoleNamed(a.role().to_string());
  std::copy(a.guid_prefix().begin(), a.guid_prefix().end(), std::begin(known.prefix.value));
}

Period::Period(double dt_s) : dt_(std::chrono::nanoseconds(static_cast<long long>(std::llround(dt_s * 1e9)))) {
  // Periods start at multiples of dt of the steady clock, so that the processes of one host tick together.
  const auto now = std::chrono::steady_clock::now().time_since_epoch();
  next_ = std::chrono::steady_clock::time_point((now / dt_) * dt_);
}

void Period::Wait() {
  next_ += dt_;
  const auto now = std::chrono::steady_clock::now();
  if (now > next_ + dt_ / 2) {
    ++overruns_;
    // Late: skip to the boundary just passed rather than racing to catch up, and stay on the boundaries: a timer
    // that drifted off them would leave this process a fixed fraction of a period behind the others.
    next_ = std::chrono::steady_clock::time_point((now.time_since_epoch() / dt_) * dt_);
    return;
  }
  std::this_thread::sleep_until(next_);
}

std::chrono::steady_clock::time_point Period::NextAt(double fraction) const {
  const auto now = std::chrono::steady_clock::now().time_since_epoch();
  const auto point = (now / dt_) * dt_ + std::chrono::duration_cast<std::chrono::nanoseconds>(dt_ * fraction);
  return std::chrono::steady_clock::time_point(point > now ? point : point + dt_);
}

std::pair<double, double> MedianAndP99(std::vector<double>* v) {
  if (v->empty()) return {0.0, 0.0};
  std::sort(v->begin(), v->end());
  return {(*v)[(v->size() - 1) / 2], (*v)[static_cast<size_t>(0.99 * (v->size() - 1))]};
}



FaultHook::FaultHook(dds::Bus& bus, const std::string& participant)
    : bus_(bus), participant_(participant), commands_(bus, kFaultTopic, "control") {}

void FaultHook::Poll(std::vector<msg::FaultCommand>* measurement_faults) {
  std::vector<msg::FaultCommand> mine;
  {
    std::lock_guard<std::mutex> lock(bus_.mutex());
    for (auto& q = commands_.queue(); !q.empty(); q.pop_front()) {
      if (q.front().participant().to_string() == participant_) mine.push_back(q.front());
    }
  }
  const auto now = std::chrono::steady_clock::now();
  for (const msg::FaultCommand& f : mine) {
    const std::optional<ParticipantFault> kind = ParticipantFaultNamed(f.kind().to_string());
    const bool finite_duration = std::isfinite(f.duration_s());
    if (kind == ParticipantFault::kDelay && std::isfinite(f.value()) && f.value() > 0 && finite_duration) {
      std::fprintf(stderr, "%s: fault injected: every sample delayed by %.3f s for %.3f s\n", participant_.c_str(),
                   f.value(), f.duration_s());
      bus_.delay_line().SetDelay(std::chrono::nanoseconds(static_cast<long long>(f.value() * 1e9)));
      delay_ends_ = now + std::chrono::nanoseconds(static_cast<long long>(f.duration_s() * 1e9));
    } else if (kind == ParticipantFault::kSpin && finite_duration && f.duration_s() > 0) {
      std::fprintf(stderr, "%s: fault injected: the loop runs on for %.3f s without blocking\n", participant_.c_str(),
                   f.duration_s());
      const auto until = now + std::chrono::nanoseconds(static_cast<long long>(f.duration_s() * 1e9));
      while (std::chrono::steady_clock::now() < until) {
      }
    } else if ((kind == ParticipantFault::kDrop || kind == ParticipantFault::kStale) && measurement_faults) {
      measurement_faults->push_back(f);
    } else {
      std::fprintf(stderr, "%s: ignored a fault command of kind '%s'\n", participant_.c_str(),
                   f.kind().to_string().c_str());
    }
  }
  if (delay_ends_ && now >= *delay_ends_) {
    bus_.delay_line().SetDelay(std::chrono::nanoseconds(0));
    delay_ends_.reset();
    std::fprintf(stderr, "%s: delay fault over\n", participant_.c_str());
  }
}


namespace {
double ProcessCpuSeconds() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  auto seconds = [](const timeval& t) { return static_cast<double>(t.tv_sec) + 1e-6 * static_cast<double>(t.tv_usec); };
  return seconds(usage.ru_utime) + seconds(usage.ru_stime);
}
}  // namespace

void MissionCpuTime::Start() {
  if (!start_s_) start_s_ = ProcessCpuSeconds();
}

void MissionCpuTime::Stop() {
  if (start_s_ && !stop_s_) stop_s_ = ProcessCpuSeconds();
}

double MissionCpuTime::seconds() const {
  if (!start_s_) return 0;
  return (stop_s_ ? *stop_s_ : ProcessCpuSeconds()) - *start_s_;
}

void WriteFigures(const std::string& path, const std::vector<std::pair<std::string, double>>& figures) {
  if (path.empty()) return;
  sched_param param{};
  const double priority = sched_getscheduler(0) == SCHED_RR && sched_getparam(0, &param) == 0 ? param.sched_priority : 0;
  std::vector<std::pair<std::string, double>> all = figures;
  all.emplace_back("realtime_priority", priority);
  all.emplace_back("cpu", PinnedCpu());
  std::string json = "{";
  for (size_t k = 0; k < all.size(); ++k) {
    char number[40];
    std::snprintf(number, sizeof number, "%.10g", std::isfinite(all[k].second) ? all[k].second : 0.0);
    json += std::string(k ? ", " : "") + "\"" + all[k].first + "\": " + number;
  }
  json += "}\n";
  const std::string partial = path + ".partial";
  std::ofstream(partial) << json;
  std::filesystem::rename(partial, path);
}

}  // namespace caging::wire
