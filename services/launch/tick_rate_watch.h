// Whether a lockstep mission has slowed down for good: work that came onto a CPU its processes are pinned to after
// the start (the launcher's probe saw the CPUs only then). Pinned beside a process that computes without a break, a
// woken process of the tick waits for that process's time slice, and so does every tick: a 3-robot mission ran
// 3.5 ms a tick against 0.29 pinned to the free CPU and 0.45 not pinned; a 12-robot one 3.3 ms against 1.2 moved to
// the free CPU (docs/distributed.md, Lockstep). Unloaded, a 12-robot mission's windows ran at 0.66-1 times its
// fastest; a stall of the host (tens of milliseconds) takes a fifth of a window. An answer costs the launcher a
// probe of the CPUs (0.1 s), which moves nothing where no CPU is held.
#pragma once

#include <chrono>
#include <cstdint>
#include <optional>

namespace caging {

class TickRateWatch {
 public:
  using Clock = std::chrono::steady_clock;
  static constexpr std::chrono::milliseconds kWindow{250};
  static constexpr int kSlowWindows = 2;           // in a row
  static constexpr double kSlowFraction = 0.5;  // of the fastest window's rate

  struct Slowdown {
    double fastest_ticks_per_s, now_ticks_per_s;
  };

  // The ticks recorded by `now`. Answers at the end of the window that makes kSlowWindows in a row under
  // kSlowFraction of the fastest whole window so far; and again only once the rate has fallen so from the fastest
  // window after that answer.
  std::optional<Slowdown> Observe(Clock::time_point now, std::uint64_t ticks);

 private:
  std::optional<Clock::time_point> window_start_;
  std::uint64_t window_start_ticks_ = 0;
  double fastest_ = 0;
  int slow_in_a_row_ = 0;
};

}  // namespace caging
