// Which samples a realtime period's record is made of. In a realtime mission every process counts its own ticks,
// and the recorder, a normal process among realtime ones, is often woken after several periods' samples have come:
// the newest of everything at that moment belongs to a later period than some of the statuses it then writes. So
// the coordinator's status names, for the period it ran, the tick of each robot's state and the environment's
// round (term, tick) it computed from (the measurement that carries those states), and a record is made of those
// states, that measurement, and the torques each robot reports applying over the period (in its next state).
// What has not come within the wait (a sample lost with its process) is taken as the newest seen.
#pragma once

#include <chrono>
#include <cstdint>
#include <deque>
#include <map>
#include <optional>
#include <vector>

#include "caging/messages.h"

namespace caging {

// Everything crossing the wire for one period.
struct PeriodSamples {
  std::map<int, msg::RobotState> states;
  std::optional<msg::TeamMeasurement> measurement;  // the object's state with it
  std::optional<msg::StepStatus> status;
};

class PeriodMatcher {
 public:
  using Clock = std::chrono::steady_clock;
  // robots: the scene's; wait: how long after its status a period waits for its samples.
  PeriodMatcher(int robots, Clock::duration wait) : robots_(robots), wait_(wait) {}

  void Add(const msg::RobotState& state);
  void Add(const msg::TeamMeasurement& measurement);
  void Add(const msg::StepStatus& status, Clock::time_point arrived);

  struct Period {
    msg::StepStatus status;
    PeriodSamples now;    // the states and measurements the period was computed from
    PeriodSamples after;  // the robots' next states (the torques they applied over it), nothing else
    bool complete = true;  // false: something did not come in time and the newest seen stands for it
  };
  // The next period to record, in tick order, once its samples are in or its wait is over at `now`. Statuses of
  // ticks before `next_tick` (recorded already: a coordinator that was away may report one again) are dropped.
  std::optional<Period> Next(std::uint64_t next_tick, Clock::time_point now);

  // The newest of everything (every robot's state, the measurement).
  const PeriodSamples& latest() const { return latest_; }

 private:
  const msg::RobotState* FindState(int robot, std::uint64_t tick) const;
  const msg::TeamMeasurement* FindRound(std::uint32_t term, std::uint64_t tick) const;

  int robots_;
  Clock::duration wait_;
  std::deque<msg::RobotState> states_;  // the recent ones, newest last
  std::deque<msg::TeamMeasurement> measurements_;  // the recent ones, newest last
  std::multimap<std::uint64_t, std::pair<msg::StepStatus, Clock::time_point>> statuses_;  // by tick
  PeriodSamples latest_;
};

}  // namespace caging
