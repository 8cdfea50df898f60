// The faults' clock of a realtime mission: wall-clock time since the mission's first period, which the mission
// keeps to (the periods nobody controlled are logged as held). Injection, detection and recovery are all read on
// it, as they happen at the launcher; the tick of a status would put a takeover's back-filled periods at the wrong
// time.
//
// The start is read from the statuses as they arrive: a status of tick k is sent k periods after the start at the
// earliest, so each one bounds the start from above, and the clock starts at the tightest bound so far. Taken from
// the first status alone, a start read where that status came late (the launcher not run for 70 ms at the start)
// put the whole mission's faults that late on the mission: a coordinator killed "at 10 s" was killed at its tick
// 1008.
#pragma once

#include <chrono>
#include <cstdint>
#include <optional>

namespace caging {

class MissionClock {
 public:
  using Clock = std::chrono::steady_clock;

  explicit MissionClock(double period_s) : period_s_(period_s) {}

  // A status of `tick` that arrived at `arrival`: the start moves earlier where it bounds it tighter.
  void ObserveStatus(std::uint64_t tick, Clock::time_point arrival);

  bool started() const { return start_.has_value(); }
  // Seconds since the mission's start at `t` (0 before the first status).
  double At(Clock::time_point t) const;
  // When a sample stamped `stamp_ns` on this host's steady clock was sent, on the mission's clock; nullopt before
  // the first status or for a sample without a stamp.
  std::optional<double> SentAt(std::uint64_t stamp_ns) const;

 private:
  double period_s_;
  std::optional<Clock::time_point> start_;
};

}  // namespace caging
