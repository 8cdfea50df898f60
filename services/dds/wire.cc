#include "wire.h"

#include <fcntl.h>
#include <sched.h>
#include <sys/prctl.h>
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

// What a process at a realtime priority may run without blocking (RLIMIT_RTTIME): 20 periods of the default
// scene, twice a SCHED_RR time slice. The control loops block every period, and Fast DDS's threads on every
// sample; its flow controller, which may spin on a writer's lock (docs/distributed.md), within a slice.
constexpr rlim_t kRunawayUs = 200'000;
// The kernel's SIGXCPU at that limit: said, then taken as it comes by default (the process ends; the supervisor
// sees a death). The message is made before, as a handler may only write.
char runaway_message[256];
size_t runaway_message_size = 0;
void OnRunaway(int signal) {
  if (write(STDERR_FILENO, runaway_message, runaway_message_size) < 0) {
    // nothing more a handler could do to say it
  }
  std::raise(signal);  // SA_RESETHAND | SA_NODEFER: the default action, now
}

// A loop at a realtime priority that never blocks (a runaway) keeps every process of the normal scheduler off its
// CPU, and the others of its priority but for a time slice in two: the kernel ends it.
void LimitRunaway(const std::string& who) {
  runaway_message_size = static_cast<size_t>(std::max(
      0, std::snprintf(runaway_message, sizeof runaway_message,
                       "%s: ran %.1f s at a realtime priority without blocking (RLIMIT_RTTIME): a runaway, ended\n",
                       who.c_str(), static_cast<double>(kRunawayUs) / 1e6)));
  runaway_message_size = std::min(runaway_message_size, sizeof runaway_message - 1);
  struct sigaction action {};
  action.sa_handler = OnRunaway;
  action.sa_flags = SA_RESETHAND | SA_NODEFER;
  sigaction(SIGXCPU, &action, nullptr);
  // The hard limit kills (SIGKILL) a process that went on past the soft one's signal.
  const rlimit limit{kRunawayUs, kRunawayUs + 1'000'000};
  if (setrlimit(RLIMIT_RTTIME, &limit) != 0) {
    std::cerr << who << ": cannot limit the time it may run without blocking (" << std::strerror(errno)
              << "): a runaway at its realtime priority would not be ended\n";
  }
}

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

std::vector<std::string> BusValueFlags() { return {"--domain", "--transport", "--discovery-server", "--profiles"}; }

std::vector<std::string> ServiceValueFlags() {
  std::vector<std::string> flags = BusValueFlags();
  flags.insert(flags.end(), {"--config", "--stats", "--realtime-priority", "--cpu", "--scheduler", "--cpu-idle"});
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
    } else if (kind && IsMeasurementFault(*kind) && measurement_faults) {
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

void PinToCpu(int cpu) {
  cpu_set_t cpus;
  CPU_ZERO(&cpus);
  CPU_SET(cpu, &cpus);
  if (sched_setaffinity(0, sizeof cpus, &cpus) != 0) {
    throw UsageError("--cpu " + std::to_string(cpu) + ": this process may not run on that CPU (" +
                     std::strerror(errno) + ")");
  }
}

std::string CpuIdleDriver(const std::string& file) {
  std::ifstream in(file);
  std::string driver;
  in >> driver;
  return driver;
}

long long DamonSampleIntervalUs(const std::string& admin) {
  namespace fs = std::filesystem;
  long long shortest = 0;
  std::error_code error;
  for (const fs::directory_entry& kdamond : fs::directory_iterator(fs::path(admin) / "kdamonds", error)) {
    std::string state;
    std::ifstream(kdamond.path() / "state") >> state;
    if (state != "on") continue;
    for (const fs::directory_entry& context : fs::directory_iterator(kdamond.path() / "contexts", error)) {
      long long sample_us = 0;
      std::ifstream(context.path() / "monitoring_attrs" / "intervals" / "sample_us") >> sample_us;
      if (sample_us > 0 && (shortest == 0 || sample_us < shortest)) shortest = sample_us;
    }
  }
  return shortest;
}

IdleCpuPolling::IdleCpuPolling(const std::string& who) {
  // Only a cpuidle driver's governor reads the latency request; without one every idle CPU takes the
  // architecture's default idle (a halt), whatever is asked.
  if (CpuIdleDriver() == "none") {
    std::cerr << who << ": cannot keep the idle CPUs polling: this kernel has no cpuidle driver "
              << "(/sys/devices/system/cpu/cpuidle/current_driver: none), and without one an idle CPU halts whatever "
              << "latency is asked (--cpu-idle halt does not ask)\n";
    return;
  }
  fd_ = open("/dev/cpu_dma_latency", O_WRONLY | O_CLOEXEC);
  const std::int32_t latency_us = 0;
  if (fd_ >= 0 && write(fd_, &latency_us, sizeof latency_us) == static_cast<ssize_t>(sizeof latency_us)) return;
  const int error = errno;
  if (fd_ >= 0) close(fd_);
  fd_ = -1;
  std::cerr << who << ": cannot keep the idle CPUs polling (/dev/cpu_dma_latency: " << std::strerror(error)
            << "): they halt as before (--cpu-idle halt does not ask)\n";
}

IdleCpuPolling::~IdleCpuPolling() {
  if (fd_ >= 0) close(fd_);
}

namespace {
// Like a realtime priority, a speed-up the system may refuse: the process then runs as it would have.
void EnterBatchPolicy(const std::string& who) {
  const sched_param param{};
  if (sched_setscheduler(0, SCHED_BATCH, &param) != 0) {
    std::cerr << who << ": cannot run on SCHED_BATCH (" << std::strerror(errno) << "): running on the normal "
              << "scheduler\n";
  }
}
}  // namespace

void EnterObserverScheduling(const std::string& who) {
  EnterBatchPolicy(who);
  // On Linux the calling thread's alone (NPTL), and inherited by the threads it starts.
  if (setpriority(PRIO_PROCESS, 0, kObserverNice) != 0) {
    std::cerr << who << ": cannot run at nice " << kObserverNice << " (" << std::strerror(errno) << ")\n";
  }
}

void EnterScheduling(Mode mode, const ServiceOptions& options, const std::string& who) {
  if (options.cpu >= 0) PinToCpu(options.cpu);
  if (options.idle_cpu_polling) static const IdleCpuPolling polling(who);
  if (options.batch) EnterBatchPolicy(who);
  const int priority = options.realtime_priority;
  if (priority == 0) return;
  if (mode != Mode::kRealtime) throw UsageError("--realtime-priority needs --mode realtime");
  sched_param param{};
  param.sched_priority = priority;
  if (sched_setscheduler(0, SCHED_RR, &param) != 0) {
    std::cerr << who << ": cannot run at SCHED_RR priority " << priority << " (" << std::strerror(errno)
              << "): running on the normal scheduler\n";
    return;
  }
  LimitRunaway(who);
}

std::vector<int> AllowedCpus(pid_t thread) {
  cpu_set_t cpus;
  CPU_ZERO(&cpus);
  std::vector<int> allowed;
  if (sched_getaffinity(thread, sizeof cpus, &cpus) != 0) return allowed;
  for (int cpu = 0; cpu < CPU_SETSIZE; ++cpu) {
    if (CPU_ISSET(cpu, &cpus)) allowed.push_back(cpu);
  }
  return allowed;
}

namespace {
// The threads of process `pid` (0: this one) as /proc lists them now; none if it is gone.
std::vector<pid_t> ThreadsOf(pid_t pid) {
  const std::string tasks = pid == 0 ? "/proc/self/task" : "/proc/" + std::to_string(pid) + "/task";
  std::vector<pid_t> threads;
  std::error_code error;
  for (const auto& task : std::filesystem::directory_iterator(tasks, error)) {
    threads.push_back(static_cast<pid_t>(std::stol(task.path().filename().string())));
  }
  return threads;
}
}  // namespace

bool MoveProcessTo(pid_t pid, const std::vector<int>& cpus) {
  cpu_set_t set;
  CPU_ZERO(&set);
  for (int cpu : cpus) CPU_SET(cpu, &set);
  bool moved = true;
  for (pid_t thread : ThreadsOf(pid)) {
    if (sched_setaffinity(thread, sizeof set, &set) != 0 && errno != ESRCH) moved = false;
  }
  return moved;
}

int PinnedCpu() {
  int pinned = -1;
  for (pid_t thread : ThreadsOf(0)) {
    const std::vector<int> cpus = AllowedCpus(thread);
    if (cpus.empty()) continue;  // the thread ended meanwhile
    if (cpus.size() != 1 || (pinned >= 0 && cpus[0] != pinned)) return -1;
    pinned = cpus[0];
  }
  return pinned;
}

std::map<int, double> BatchWaitShares(const std::vector<int>& cpus, std::chrono::milliseconds window) {
  using Clock = std::chrono::steady_clock;
  constexpr std::chrono::milliseconds kProbeSleep{1};
  std::vector<std::optional<double>> shares_by_index(cpus.size());
  std::vector<std::thread> probes;
  for (size_t k = 0; k < cpus.size(); ++k) {
    probes.emplace_back([&, k] {
      cpu_set_t set;
      CPU_ZERO(&set);
      CPU_SET(cpus[k], &set);
      const sched_param param{};
      // Moved there, the thread waits to run on that CPU as a woken one does: a CPU held from the start (a
      // realtime process spinning there) is waited for from the start, not only once it lets go. Each thread
      // probes for the whole window from its own start, however late that was.
      const Clock::time_point asked = Clock::now(), end = asked + window;
      if (sched_setaffinity(0, sizeof set, &set) != 0) return;
      Clock::duration late = Clock::now() - asked;
      if (sched_setscheduler(0, SCHED_BATCH, &param) != 0) return;
      prctl(PR_SET_TIMERSLACK, 1UL);  // not the default 50 us of lateness with every sleep
      for (Clock::time_point due = Clock::now() + kProbeSleep; due < end; due = Clock::now() + kProbeSleep) {
        std::this_thread::sleep_until(due);
        late += Clock::now() - due;
      }
      shares_by_index[k] = std::chrono::duration<double>(late) / std::chrono::duration<double>(Clock::now() - asked);
    });
  }
  for (std::thread& probe : probes) probe.join();
  std::map<int, double> shares;
  for (size_t k = 0; k < cpus.size(); ++k) {
    if (shares_by_index[k]) shares[cpus[k]] = *shares_by_index[k];
  }
  return shares;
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
