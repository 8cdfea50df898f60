#include "coordinator_leadership.h"

#include <algorithm>

namespace caging::replication {

CoordinatorLeadership::CoordinatorLeadership(std::uint32_t id, bool standby, double dt_s, Clock::time_point now)
    : dt_s_(dt_s), lead_{standby ? 0u : 1u, id}, following_(standby), last_iteration_(now) {}

CoordinatorLeadership::State CoordinatorLeadership::state() const {
  if (!following_) return State::kLeading;
  if (leader_finished_) return State::kEnded;
  return cut_off_ ? State::kCutOff : State::kFollowing;
}

CoordinatorLeadership::Clock::duration CoordinatorLeadership::Periods(int k) const {
  return std::chrono::nanoseconds(static_cast<long long>(k * dt_s_ * 1e9));
}

void CoordinatorLeadership::Iteration(Clock::time_point now) {
  if (now - last_iteration_ > Periods(kStallPeriods)) awake_since_ = now;
  last_iteration_ = now;
}

bool CoordinatorLeadership::Silent(Clock::time_point heard, Clock::time_point now) const {
  return now - std::max(heard, awake_since_) > Periods(kSilentPeriods);
}

CoordinatorLeadership::Heard CoordinatorLeadership::HearStatus(const Lead& theirs, std::uint64_t tick, bool finished,
                                                               Clock::time_point now) {
  // One behind the coordinator followed (a leader replaced, reporting on until it hears of it) says nothing of
  // whether the one followed is alive, and does not end the mission.
  if (leader_ && Ahead(*leader_, theirs)) return Heard::kBehind;
  if (finished) {
    leader_finished_ = true;
    return Heard::kEnd;
  }
  Heard heard = Heard::kHeard;
  if (!leader_ || Ahead(theirs, *leader_) || tick >= leader_tick_) {
    leader_ = theirs;
    leader_tick_ = tick;
    heard = Heard::kNewest;
  }
  leader_heard_ = now;
  // Another coordinator leads under a higher term: it took over while this one was away (frozen, stalled, cut
  // off). Step back, whatever the ticks.
  if (!following_ && Ahead(theirs, lead_)) {
    following_ = true;
    leader_ = theirs;  // (it is ahead of any leader this one took over from, too)
    leader_tick_ = tick;
    heard = Heard::kSteppedBack;
  }
  return heard;
}

CoordinatorLeadership::StandbyDecision CoordinatorLeadership::StandbyPeriod(const EnvironmentHeard& environment,
                                                                            Clock::time_point now) {
  StandbyDecision d;
  if (leader_finished_) {
    d.step = Step::kEnd;
    return d;
  }
  const bool leader_silent = leader_ && Silent(leader_heard_, now);  // nobody to take over from before one is heard
  // The robots are heard without the leader: a measurement more than a period after the leader's last status, not
  // silent itself, with a robot's new state. (The measurement of a period comes before the leader's status of it:
  // one that came after the last status may be of the same period, the link cut between the two.)
  const bool hears_the_robots = environment.measurement && !Silent(*environment.measurement, now) &&
                                *environment.measurement - leader_heard_ > Periods(1) && environment.robots_heard;
  const bool cut_off = leader_silent && !hears_the_robots;
  d.entered_cut_off = cut_off && !cut_off_;
  cut_off_ = cut_off;
  if (!leader_silent) return d;
  if (cut_off) {
    d.step = Step::kCutOff;
    return d;
  }
  following_ = false;
  cut_off_ = false;
  ++takeovers_;
  lead_.term = leader_->term + 1;
  d.step = Step::kTakeOver;
  d.leader_silent_for = now - leader_heard_;
  return d;
}

const char* StateName(CoordinatorLeadership::State state) {
  switch (state) {
    case CoordinatorLeadership::State::kLeading: return "leading";
    case CoordinatorLeadership::State::kFollowing: return "following";
    case CoordinatorLeadership::State::kCutOff: return "cut off";
    case CoordinatorLeadership::State::kEnded: return "ended";
  }
  return "unknown";
}

}  // namespace caging::replication
