#include "nodes/period_matcher.h"

namespace caging {

namespace {

// How many periods of samples are kept to be named by a status (5 s at dt = 0.01 s). A coordinator restarted
// mid-mission reports the periods it missed at once, each naming the samples of its own period: through a
// Discovery Server some 120 periods back, and some 320 once it has waited for its first to be acknowledged.
constexpr size_t kRecentPeriods = 512;

}  // namespace

void PeriodMatcher::Add(const msg::RobotState& state) {
  states_.push_back(state);
  if (states_.size() > kRecentPeriods * static_cast<size_t>(robots_)) states_.pop_front();
  latest_.states[static_cast<int>(state.robot_id())] = state;
}

void PeriodMatcher::Add(const msg::TeamMeasurement& measurement) {
  measurements_.push_back(measurement);
  if (measurements_.size() > kRecentPeriods) measurements_.pop_front();
  latest_.measurement = measurement;
}

void PeriodMatcher::Add(const msg::StepStatus& status, Clock::time_point arrived) {
  statuses_.emplace(status.tick(), std::make_pair(status, arrived));
}

// Newest first: a restarted process counts its ticks from 0 again, and its samples are the ones meant.
const msg::RobotState* PeriodMatcher::FindState(int robot, std::uint64_t tick) const {
  for (auto it = states_.rbegin(); it != states_.rend(); ++it) {
    if (static_cast<int>(it->robot_id()) == robot && it->tick() == tick) return &*it;
  }
  return nullptr;
}

const msg::TeamMeasurement* PeriodMatcher::FindRound(std::uint32_t term, std::uint64_t tick) const {
  for (auto it = measurements_.rbegin(); it != measurements_.rend(); ++it) {
    if (it->term() == term && it->tick() == tick) return &*it;
  }
  return nullptr;
}

std::optional<PeriodMatcher::Period> PeriodMatcher::Next(std::uint64_t next_tick, Clock::time_point now) {
  while (!statuses_.empty() && statuses_.begin()->first < next_tick) statuses_.erase(statuses_.begin());
  if (statuses_.empty()) return std::nullopt;
  const auto& [status, arrived] = statuses_.begin()->second;
  Period period;
  period.status = status;
  for (int i = 0; i < robots_; ++i) {
    const bool named = i < static_cast<int>(status.state_ticks().size());
    const msg::RobotState* used = named ? FindState(i, status.state_ticks()[i]) : nullptr;
    const msg::RobotState* next = named ? FindState(i, status.state_ticks()[i] + 1) : nullptr;
    if (used) {
      period.now.states[i] = *used;
    } else {
      period.complete = false;
      if (latest_.states.count(i)) period.now.states[i] = latest_.states.at(i);
    }
    if (next) {
      period.after.states[i] = *next;
    } else {
      period.complete = false;
    }
  }
  // The object of the same instant as the states: in the measurement the coordinator names, which carries them.
  if (const msg::TeamMeasurement* measurement = FindRound(status.environment_term(), status.environment_tick())) {
    period.now.measurement = *measurement;
  } else {
    period.complete = false;
    period.now.measurement = latest_.measurement;
  }
  if (!period.complete && now - arrived < wait_) return std::nullopt;
  statuses_.erase(statuses_.begin());
  return period;
}

}  // namespace caging
