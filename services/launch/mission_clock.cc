#include "mission_clock.h"

namespace caging {

void MissionClock::ObserveStatus(std::uint64_t tick, Clock::time_point arrival) {
  const auto since_start = std::chrono::duration_cast<Clock::duration>(
      std::chrono::duration<double>(static_cast<double>(tick) * period_s_));
  const Clock::time_point bound = arrival - since_start;
  if (!start_) {
    start_ = bound;
    first_arrival_ = arrival;
  } else if (bound < *start_ && arrival - first_arrival_ <= kSettling) {
    start_ = bound;
  }
}

double MissionClock::At(Clock::time_point t) const {
  if (!start_) return 0;
  return std::chrono::duration<double>(t - *start_).count();
}

std::optional<double> MissionClock::SentAt(std::uint64_t stamp_ns) const {
  if (!start_ || stamp_ns == 0) return std::nullopt;
  return At(Clock::time_point(std::chrono::nanoseconds(stamp_ns)));
}

}  // namespace caging
