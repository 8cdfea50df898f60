// The launcher's child processes: starting them, reaping them, stopping them, and where on the host they run.
#pragma once

#include <sys/types.h>

#include <chrono>
#include <optional>
#include <string>
#include <vector>

namespace caging::launch {

// A process the launcher started: how it is, and what it takes to start it again.
struct Child {
  std::string name;
  pid_t pid = -1;
  int status = 0;
  bool exited = false;
  std::string binary, log_path;
  std::vector<std::string> args;
  int restarts = 0;
  std::optional<std::chrono::steady_clock::time_point> restart_at;
  bool killed_once = false;  // it died of a signal at some point: it may have left shared-memory files
  int cpu_index = 0;         // into CpuPlan
  bool stopped = false;      // stopped by a signal (SIGSTOP, from here or anyone), as the kernel last reported
  bool stop_changed = false; // stopped or continued since the supervisor last looked
};

// Where the processes of the mission run when they are pinned, by index into the CPUs the launcher may use (taken
// modulo their number): the environment and the coordinator, whose parts of a tick come one after the other, share
// index 0, so that the measurement passes between them on one core; robot i runs on index 1 + i, round-robin from
// the next core on; the recorder and the standbys on index 1. Nowhere in particular when pinning is off. On a
// single CPU each process is pinned to it all the same, for the SCHED_BATCH that comes with a pinned lockstep
// process (a woken batch thread lets the one that woke it finish its delivery: a tick takes some 25 % less).
struct CpuPlan {
  std::vector<int> allowed;
  std::optional<int> For(int index) const {
    if (allowed.empty()) return std::nullopt;
    return allowed[static_cast<size_t>(index) % allowed.size()];
  }
};

// --pin-cpus auto: the CPUs the launcher may use, but those where a woken SCHED_BATCH thread pinned there would
// wait for other work (wire::BatchWaitShares, over a tenth of a second before the processes start), said on
// stderr. Such a thread waits for whatever runs on its CPU to block or use up its slice, so a CPU that another
// process holds stretches every tick (a busy loop on one of two CPUs made a 3-robot tick twelve times slower pinned
// over both than pinned to the free one). The probe waits a few per cent of the time on an idle CPU (for the CPU
// to wake) or beside another mission (its processes block soon), most of the time beside a busy loop. Work that
// leaves the CPU free much of the time costs less than leaving the CPU out, so only a CPU where the probe waits
// for most of its time is left out. Load that comes after the start is seen once it slows the mission down for
// good (TickRateWatch): the CPUs are probed again then, with the mission running, and a CPU left out is probed
// again every second, to be taken back once it is free. `allowed`: the launcher's own CPUs.
std::vector<int> PinnableCpus(const std::vector<int>& allowed, bool say_what_is_left_out = true);

// CPUs as a person and taskset write them: "0,1".
std::string CpuList(const std::vector<int>& cpus);

// Starts binary with args, its output appended to log_path.
Child Spawn(const std::string& name, const std::string& binary, const std::vector<std::string>& args,
            const std::string& log_path);

// Reaps children that exited, and notes those the kernel reports stopped or continued; returns the first one that
// failed (non-zero or by a signal), or null.
Child* Reap(std::vector<Child>& children);

// Asks every process still running to stop, and makes sure it does, cleaning after any it had to kill.
void StopAll(std::vector<Child>& children, std::chrono::milliseconds grace);

// How a child ended, for a person: "robot-2 was killed by signal 9", "environment exited with code 3".
std::string Describe(const Child& c);

}  // namespace caging::launch
