// The realtime recorder's matching of a status to the samples it names (services/nodes/period_matcher.h).
#include "nodes/period_matcher.h"

#include <gtest/gtest.h>

namespace caging {
namespace {

using Clock = PeriodMatcher::Clock;
constexpr auto kWait = std::chrono::milliseconds(50);

msg::RobotState State(int robot, std::uint64_t tick, double x) {
  msg::RobotState s;
  s.robot_id(robot);
  s.tick(tick);
  s.q({x, 0, 0});
  s.applied_wheel_torques({x, x, x});
  return s;
}

// The team's measurement: the object at x, robot i pushed by forces[i] along x.
msg::TeamMeasurement Measurement(std::uint32_t term, std::uint64_t tick, double x, const std::vector<double>& forces) {
  msg::TeamMeasurement e;
  e.term(term);
  e.tick(tick);
  e.object_position({x, 0});
  for (double f : forces) e.contact_force().insert(e.contact_force().end(), {f, 0.0});
  return e;
}

msg::StepStatus Status(std::uint64_t tick, std::vector<std::uint64_t> state_ticks, std::uint32_t term,
                       std::uint64_t environment_tick) {
  msg::StepStatus s;
  s.tick(tick);
  s.state_ticks(state_ticks);
  s.environment_term(term);
  s.environment_tick(environment_tick);
  return s;
}

// Period k: robot 0's state of tick 10 + k, robot 1's of 20 + k, and the environment's round 30 + k (term 1)
// measured from those two states, the object at 3 + k.
void AddPeriodsOfTwoRobots(PeriodMatcher* m, std::uint64_t periods) {
  for (std::uint64_t k = 0; k < periods; ++k) {
    m->Add(State(0, 10 + k, 1.0 + k));
    m->Add(State(1, 20 + k, 2.0 + k));
    msg::TeamMeasurement measurement = Measurement(1, 30 + k, 3.0 + k, {4.0 + k, 5.0 + k});
    measurement.states({State(0, 10 + k, 1.0 + k), State(1, 20 + k, 2.0 + k)});
    m->Add(measurement);
  }
}

// Two robots whose ticks differ (processes count their own), an environment round of its own count; samples of
// the next periods already in when the record is made, as when the recorder is woken late.
TEST(PeriodMatcher, ARecordIsMadeOfTheSamplesItsStatusNamesNotTheNewest) {
  PeriodMatcher m(2, kWait);
  const Clock::time_point t0 = Clock::now();
  AddPeriodsOfTwoRobots(&m, 4);
  m.Add(Status(7, {11, 21}, 1, 31), t0);
  const auto period = m.Next(0, t0);
  ASSERT_TRUE(period);
  EXPECT_TRUE(period->complete);
  EXPECT_EQ(period->status.tick(), 7u);
  EXPECT_EQ(period->now.states.at(0).tick(), 11u);
  EXPECT_EQ(period->now.states.at(1).q()[0], 3.0);
  EXPECT_EQ(period->now.measurement->object_position()[0], 4.0);
  EXPECT_EQ(period->now.measurement->contact_force()[2], 6.0);
  // The torques applied over the period come with each robot's next state.
  EXPECT_EQ(period->after.states.at(0).tick(), 12u);
  EXPECT_EQ(period->after.states.at(1).applied_wheel_torques()[0], 4.0);
  EXPECT_FALSE(period->after.measurement);  // the measurement of the next states is another period's
  EXPECT_EQ(m.latest().measurement->object_position()[0], 6.0);
  EXPECT_FALSE(m.Next(8, t0));
}

// A coordinator restarted mid-mission reports the periods it missed at once, each naming the samples of its own
// period: through a Discovery Server some 120 periods back. Those are still there to be named, where 64 were kept.
TEST(PeriodMatcher, APeriodFarBackIsStillMadeOfItsOwnSamples) {
  PeriodMatcher m(2, kWait);
  const Clock::time_point t0 = Clock::now();
  AddPeriodsOfTwoRobots(&m, 300);
  m.Add(Status(5, {10 + 100, 20 + 100}, 1, 30 + 100), t0);  // period 100 of 300
  const auto period = m.Next(0, t0);
  ASSERT_TRUE(period);
  EXPECT_TRUE(period->complete);
  EXPECT_EQ(period->now.states.at(0).q()[0], 101.0);
  EXPECT_EQ(period->now.measurement->object_position()[0], 103.0);
  EXPECT_EQ(period->after.states.at(1).tick(), 121u);
}

// What has not come is waited for, up to the wait; then the newest seen stands for it, and the record says so.
TEST(PeriodMatcher, AMissingSampleIsWaitedForThenTakenAsTheNewestSeen) {
  PeriodMatcher m(1, kWait);
  const Clock::time_point t0 = Clock::now();
  m.Add(State(0, 5, 1.0));
  m.Add(State(0, 6, 2.0));
  m.Add(Measurement(1, 0, 3.0, {4.0}));
  m.Add(Status(0, {6}, 1, 0), t0);  // state 7 (the torques over the period) is not in yet
  EXPECT_FALSE(m.Next(0, t0 + kWait / 2));
  m.Add(State(0, 7, 2.5));
  const auto in_time = m.Next(0, t0 + kWait / 2);
  ASSERT_TRUE(in_time);
  EXPECT_TRUE(in_time->complete);
  EXPECT_EQ(in_time->after.states.at(0).q()[0], 2.5);

  m.Add(Status(1, {9}, 1, 1), t0);  // neither state 9 nor round 1 ever comes
  EXPECT_FALSE(m.Next(1, t0 + kWait / 2));
  const auto late = m.Next(1, t0 + kWait);
  ASSERT_TRUE(late);
  EXPECT_FALSE(late->complete);
  EXPECT_EQ(late->now.states.at(0).q()[0], 2.5);
  EXPECT_EQ(late->now.measurement->object_position()[0], 3.0);
  EXPECT_TRUE(late->after.states.empty());
}

// In tick order, each once: a status of a period already recorded (a coordinator that was away reporting it
// again) is dropped; a restarted robot counting from 0 again is found by its newest samples.
TEST(PeriodMatcher, StatusesComeOutInTickOrderOnceAndARestartedRobotsNewestSamplesCount) {
  PeriodMatcher m(1, kWait);
  const Clock::time_point t0 = Clock::now();
  m.Add(Measurement(1, 0, 0.0, {0.0}));
  m.Add(State(0, 0, 1.0));  // the process before the restart
  m.Add(State(0, 1, 1.5));
  m.Add(State(0, 0, 9.0));  // the restarted one
  m.Add(State(0, 1, 9.5));
  m.Add(Status(4, {0}, 1, 0), t0);
  m.Add(Status(3, {0}, 1, 0), t0);
  m.Add(Status(2, {0}, 1, 0), t0);
  const auto first = m.Next(3, t0);
  ASSERT_TRUE(first);
  EXPECT_EQ(first->status.tick(), 3u);
  EXPECT_EQ(first->now.states.at(0).q()[0], 9.0);
  EXPECT_EQ(first->after.states.at(0).q()[0], 9.5);
  const auto second = m.Next(4, t0);
  ASSERT_TRUE(second);
  EXPECT_EQ(second->status.tick(), 4u);
  EXPECT_FALSE(m.Next(5, t0));
}

// The environment's samples are matched by term as well as tick: a standby that took over counts from its own.
TEST(PeriodMatcher, TheEnvironmentRoundIsMatchedByTermAndTick) {
  PeriodMatcher m(1, kWait);
  const Clock::time_point t0 = Clock::now();
  m.Add(State(0, 0, 0.0));
  m.Add(State(0, 1, 0.0));
  m.Add(Measurement(1, 40, 1.0, {1.0}));
  m.Add(Measurement(2, 40, 2.0, {2.0}));
  m.Add(Status(0, {0}, 1, 40), t0);
  m.Add(Status(1, {0}, 2, 40), t0);
  EXPECT_EQ(m.Next(0, t0)->now.measurement->object_position()[0], 1.0);
  const auto second = m.Next(1, t0);
  ASSERT_TRUE(second);
  EXPECT_EQ(second->now.measurement->object_position()[0], 2.0);
  EXPECT_EQ(second->now.measurement->contact_force()[0], 2.0);
}

}  // namespace
}  // namespace caging
