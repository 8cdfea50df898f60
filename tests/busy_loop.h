// Other work on the host, as the tests make it: a process that keeps one CPU busy.
#pragma once

#include <sched.h>
#include <unistd.h>

#include <chrono>

namespace caging::testing {

// A child spinning on `cpu` under `policy` at `priority` (0 but for the realtime policies) until it is killed (the
// caller kills and reaps it), or for `spin_for` where that is given; -1 if fork failed. It exits at once, with 1,
// where it may not run on that CPU or under that policy.
inline pid_t StartBusyLoop(int cpu, int policy = SCHED_OTHER, int priority = 0,
                           std::chrono::milliseconds spin_for = std::chrono::milliseconds::max()) {
  const pid_t pid = fork();
  if (pid != 0) return pid;
  cpu_set_t cpus;
  CPU_ZERO(&cpus);
  CPU_SET(cpu, &cpus);
  sched_param param{};
  param.sched_priority = priority;
  if (sched_setaffinity(0, sizeof cpus, &cpus) != 0 || sched_setscheduler(0, policy, &param) != 0) _exit(1);
  using Clock = std::chrono::steady_clock;
  const Clock::time_point until =
      spin_for == std::chrono::milliseconds::max() ? Clock::time_point::max() : Clock::now() + spin_for;
  while (Clock::now() < until) {
  }
  _exit(0);
}

}  // namespace caging::testing
