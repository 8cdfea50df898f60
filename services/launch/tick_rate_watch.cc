#include "tick_rate_watch.h"

namespace caging {

std::optional<TickRateWatch::Slowdown> TickRateWatch::Observe(Clock::time_point now, std::uint64_t ticks) {
  if (!window_start_) {
    window_start_ = now;
    window_start_ticks_ = ticks;
    return std::nullopt;
  }
  if (now - *window_start_ < kWindow) return std::nullopt;
  const double elapsed_s = std::chrono::duration<double>(now - *window_start_).count();
  const double rate = static_cast<double>(ticks - window_start_ticks_) / elapsed_s;
  window_start_ = now;
  window_start_ticks_ = ticks;
  if (rate > fastest_) fastest_ = rate;
  slow_in_a_row_ = rate < kSlowFraction * fastest_ ? slow_in_a_row_ + 1 : 0;
  if (slow_in_a_row_ < kSlowWindows) return std::nullopt;
  const Slowdown slowdown{fastest_, rate};
  fastest_ = 0;  // what it runs at from now on is the rate to fall from
  slow_in_a_row_ = 0;
  return slowdown;
}

}  // namespace caging
