// Other work on the host, as the tests make it: a process that keeps one CPU busy.
#pragma once

#include <sched.h>
#include <unistd.h>

namespace caging::testing {

// A child spinning on `cpu` under `policy` until it is killed (the caller kills and reaps it); -1 if fork failed. It
// exits at once, with 1, where it may not run on that CPU or under that policy.
inline pid_t StartBusyLoop(int cpu, int policy = SCHED_OTHER) {
  const pid_t pid = fork();
  if (pid != 0) return pid;
  cpu_set_t cpus;
  CPU_ZERO(&cpus);
  CPU_SET(cpu, &cpus);
  const sched_param param{};
  if (sched_setaffinity(0, sizeof cpus, &cpus) != 0 || sched_setscheduler(0, policy, &param) != 0) _exit(1);
  for (volatile unsigned long spins = 0;; spins = spins + 1) {
  }
}

}  // namespace caging::testing
