// How a process of the mission is scheduled on its host: its CPU, its scheduler and priority, a runaway ended, the
// host's idle CPUs kept polling; and what the launcher probes of the host (which CPUs other work holds, the
// kernel's cpuidle driver and DAMON monitor).
#pragma once

#include <sys/types.h>

#include <chrono>
#include <map>
#include <string>
#include <vector>

#include "wire/messages.h"

namespace caging::wire {

// What --realtime-priority, --cpu, --scheduler and --cpu-idle ask for (ServiceOptions reads them).
struct SchedulingOptions {
  int realtime_priority = 0;  // SCHED_RR priority in [1, 99] for a realtime mission, 0: the normal scheduler
  int cpu = -1;               // the one CPU every thread of the process runs on, -1: wherever the kernel puts them
  // --scheduler batch: SCHED_BATCH, whose threads, woken, do not preempt the one running on their CPU (a lockstep
  // robot woken by the command lets the coordinator finish delivering it to the other robots first; the
  // environment woken by a robot's state lets it finish writing its status).
  bool batch = false;
  // --cpu-idle poll: this process keeps the host's idle CPUs polling while it runs (IdleCpuPolling).
  bool idle_cpu_polling = false;
};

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
void EnterScheduling(Mode mode, const SchedulingOptions& options, const std::string& who);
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

}  // namespace caging::wire
