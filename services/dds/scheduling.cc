#include "scheduling.h"

#include <fcntl.h>
#include <sched.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <optional>
#include <thread>

#include "caging/io/command_line.h"

namespace caging::wire {

namespace {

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

void EnterScheduling(Mode mode, const SchedulingOptions& options, const std::string& who) {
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

}  // namespace caging::wire
