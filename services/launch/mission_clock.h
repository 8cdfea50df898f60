// The faults' clock of a realtime mission: wall-clock time since the mission's first period, which the mission
// keeps to (the periods nobody controlled are logged as held). Injection, detection and recovery are all read on
// it, as they happen at the launcher; the tick of a status would put a takeover's back-filled periods at the wrong
// time.
//
// The start is read from the statuses as they arrive: a status of tick k is sent k periods after the start at the
// earliest, so each one bounds the start from above, and the clock starts at the tightest bound of the statuses of
// its first second. Taken from the first status alone, a start read where that status came late (the launcher
// stopped for 150 ms at the start) put the whole mission's faults that late on the mission: a coordinator killed
// "at 2 s" was killed at its tick 214. Later statuses leave it: a coordinator restarted from its state file counts
// its ticks from the system clock (a step of it would move the faults' clock with them), and a takeover rounds the
// periods it holds.
#pragma once

#include <chrono>
#include <cstdint>
#include <optional>

namespace caging {

class MissionClock {
 public:
  using Clock = std::chrono::steady_clock;

  explicit MissionClock(double period_s) : period_s_(period_s) {}

  static constexpr std::chrono::seconds kSettling{1};

  // A status of `tick` that arrived at `arrival`: in the first kSettling after the first status, the start moves
  // earlier where it bounds it tighter.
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
  Clock::time_point first_arrival_;
};

}  // namespace caging
