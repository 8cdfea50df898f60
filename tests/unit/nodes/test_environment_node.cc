// The environment node: when it measures, what it measures from, whose end of the mission it takes, and whom it
// waits for in realtime.
#include <gtest/gtest.h>

#include <cmath>

#include "node_harness.h"
#include "nodes/environment_node.h"

namespace caging::testing {
namespace {

using nodes::EnvironmentNode;
using Clock = std::chrono::steady_clock;

class EnvironmentNodeTest : public ::testing::Test {
 protected:
  explicit EnvironmentNodeTest(wire::Mode mode = wire::Mode::kLockstep)
      : scene_(PaperScene()), team_(StartingTeam(scene_)),
        environment_(scene_, mode, 1, false, "", out_.transport, start_) {}

  // Robot i's state of `tick`, following coordinator `coordinator` under `term` (0: none yet).
  msg::RobotState State(int i, std::uint64_t tick, std::uint32_t coordinator = 0, std::uint32_t term = 0) const {
    msg::RobotState s = wire::ToMessage(i, tick, team_, Eigen::Vector3d::Zero(), 1000 * (tick + 1));
    s.coordinator_id(coordinator);
    s.coordinator_term(term);
    return s;
  }
  void SendEveryState(std::uint64_t tick, std::uint32_t coordinator = 0, std::uint32_t term = 0) {
    for (int i = 0; i < scene_.robots(); ++i) environment_.Receive(State(i, tick, coordinator, term), start_);
  }
  static msg::MissionEnd EndFrom(std::uint32_t coordinator, std::uint32_t term) {
    msg::MissionEnd end;
    end.tick(1);
    end.coordinator_id(coordinator);
    end.coordinator_term(term);
    return end;
  }

  Scene scene_;
  TeamState team_;
  const Clock::time_point start_ = Clock::now();
  RecordingTransport out_;
  EnvironmentNode environment_;
};

TEST_F(EnvironmentNodeTest, MeasuresOnceEveryRobotsStateOfThePeriodIsIn) {
  for (int i = 0; i + 1 < scene_.robots(); ++i) environment_.Receive(State(i, 0), start_);
  environment_.Receive(State(0, 0), start_);  // again: still one missing
  environment_.Receive(State(scene_.robots() - 1, 1), start_);  // of another period
  EXPECT_TRUE(out_.Delivered().measurements.empty());
  EXPECT_EQ(environment_.missing(), 1);
  environment_.Receive(State(scene_.robots() - 1, 0), start_);
  const Sent& sent = out_.Delivered();
  ASSERT_EQ(sent.measurements.size(), 1u);
  const msg::TeamMeasurement& m = sent.measurements[0];
  EXPECT_EQ(m.tick(), 0u);
  EXPECT_EQ(wire::WhatIsWrong(m, scene_.robots(), static_cast<int>(scene_.obstacles.size())), nullptr);
  EXPECT_EQ(m.replica(), 1u);
  // Made from the states as they came, with the object at its start.
  for (int i = 0; i < scene_.robots(); ++i) EXPECT_EQ(m.states()[static_cast<size_t>(i)].stamp_ns(), 1000u) << i;
  EXPECT_EQ(wire::ObjectOf(m).position, scene_.object_start);
  EXPECT_EQ(environment_.tick(), 1u);
  EXPECT_EQ(environment_.missing(), scene_.robots());
}

TEST_F(EnvironmentNodeTest, ANonFiniteStateIsNotMeasuredFrom) {
  SendEveryState(0);
  ASSERT_EQ(out_.Delivered().measurements.size(), 1u);
  msg::RobotState bad = State(0, 1);
  bad.qdot()[1] = std::nan("");
  environment_.Receive(bad, start_);
  for (int i = 1; i < scene_.robots(); ++i) environment_.Receive(State(i, 1), start_);
  EXPECT_EQ(out_.Delivered().measurements.size(), 1u);
  EXPECT_EQ(environment_.missing(), 1);
}

TEST_F(EnvironmentNodeTest, TakesTheEndOnlyFromACoordinatorNotBehindTheOneTheRobotsFollow) {
  SendEveryState(0, 2, 2);  // the robots follow coordinator 2 of term 2, which took over from coordinator 1
  environment_.Receive(EndFrom(1, 1));
  EXPECT_FALSE(environment_.finished()) << "ended by a replaced coordinator";
  SendEveryState(1, 2, 2);
  EXPECT_EQ(out_.Delivered().measurements.size(), 2u);
  environment_.Receive(EndFrom(2, 2));
  EXPECT_TRUE(environment_.finished());
}

TEST_F(EnvironmentNodeTest, AnEndFromACoordinatorTheRobotsHaveNotReportedFollowingIsTaken) {
  SendEveryState(0);  // term 0: the robots follow no coordinator yet
  environment_.Receive(EndFrom(1, 1));
  EXPECT_TRUE(environment_.finished());
}

class RealtimeEnvironmentNodeTest : public EnvironmentNodeTest {
 protected:
  RealtimeEnvironmentNodeTest() : EnvironmentNodeTest(wire::Mode::kRealtime) {}
};

TEST_F(RealtimeEnvironmentNodeTest, WaitsForTheRobotsNotHeardInThePeriodButNotForSilentOnes) {
  const auto period = std::chrono::milliseconds(10);  // the paper scene's dt
  ASSERT_EQ(scene_.dt_s, 0.01);
  // Every robot reported in the period before; robot 2 has been silent for three periods.
  const Clock::time_point boundary = start_ + 10 * period;
  environment_.Receive(State(0, 9), boundary - period / 2);
  environment_.Receive(State(1, 9), boundary - period / 2);
  environment_.Receive(State(2, 6), boundary - 3 * period);
  EXPECT_TRUE(environment_.HeardEveryRobot());
  EXPECT_EQ(environment_.LiveRobotsNotFresh(boundary, boundary + period / 10), 2);  // robot 2 is not waited for
  environment_.Receive(State(0, 10), boundary + period / 20);
  EXPECT_EQ(environment_.LiveRobotsNotFresh(boundary, boundary + period / 10), 1);
  // A state that came just before the boundary is the period before's, however late it is taken in.
  environment_.Receive(State(1, 9), boundary - std::chrono::microseconds(1));
  EXPECT_EQ(environment_.LiveRobotsNotFresh(boundary, boundary + period / 10), 1);
}

TEST_F(RealtimeEnvironmentNodeTest, ALeaderMeasuresEveryPeriodItIsCalledFor) {
  SendEveryState(0);
  EXPECT_TRUE(out_.Delivered().measurements.empty()) << "realtime measures on the process's clock, not on arrival";
  ASSERT_TRUE(environment_.leading());
  environment_.LeadPeriod();
  environment_.LeadPeriod();
  const Sent& sent = out_.Delivered();
  ASSERT_EQ(sent.measurements.size(), 2u);
  EXPECT_EQ(sent.measurements[1].tick(), 1u);
  EXPECT_EQ(sent.measurements[1].term(), 1u);
}

}  // namespace
}  // namespace caging::testing

namespace caging::testing {
namespace {

// Two replicas fed the same robot states every realtime period, the leader's measurement handed to the standby:
// the standby publishes nothing while the leader's come, and the first period one does not come it takes over under
// term 2 with the object exactly where the leader has it. Robot 0 presses on the object, so that it moves.
TEST(EnvironmentReplicas, AStandbyInStepTakesOverWithTheLeadersObjectWhenTheLeaderFallsSilent) {
  using Clock = std::chrono::steady_clock;
  const Scene scene = PaperScene();
  TeamState team = StartingTeam(scene);
  const double reach = scene.object.radius_m + scene.robot.body_radius_m - 0.02;
  team.q.segment<2>(0) = scene.object_start + Eigen::Vector2d(-reach, 0);
  team.qdot.segment<2>(0) = Eigen::Vector2d(0.3, 0);
  const Clock::time_point t0 = Clock::now();
  const auto dt = std::chrono::milliseconds(10);
  RecordingTransport leader_out, standby_out;
  nodes::EnvironmentNode leader(scene, wire::Mode::kRealtime, 1, false, "", leader_out.transport, t0);
  nodes::EnvironmentNode standby(scene, wire::Mode::kRealtime, 2, true, "", standby_out.transport, t0);
  ASSERT_FALSE(standby.leading());
  const int silent_from = 15;
  for (int k = 0; k <= silent_from; ++k) {
    const Clock::time_point boundary = t0 + k * dt;
    for (nodes::EnvironmentNode* replica : {&leader, &standby}) {
      replica->RoundStarted(boundary);
      for (int i = 0; i < scene.robots(); ++i) {
        const auto stamp = static_cast<std::uint64_t>(std::chrono::nanoseconds(boundary.time_since_epoch()).count());
        replica->Receive(wire::ToMessage(i, k, team, Eigen::Vector3d::Zero(), stamp), boundary + dt / 10);
      }
      replica->InputsTaken(boundary + dt / 5);
    }
    leader.LeadPeriod();
    const msg::TeamMeasurement of_leader = leader_out.Delivered().measurements.back();
    if (k < silent_from) standby.Receive(of_leader, boundary + dt / 4);
    const bool heard = standby.HasLeadersMeasurementOf(boundary);
    EXPECT_EQ(heard, k < silent_from) << k;
    standby.StandbyPeriod(heard, boundary, boundary + dt / 2);
    if (k < silent_from) {
      EXPECT_TRUE(standby_out.Delivered().measurements.empty()) << "a standby published at period " << k;
      continue;
    }
    const Sent& sent = standby_out.Delivered();
    ASSERT_EQ(sent.measurements.size(), 1u) << "no takeover";
    const msg::TeamMeasurement& took_over = sent.measurements[0];
    EXPECT_TRUE(standby.leading());
    EXPECT_EQ(standby.takeovers(), 1);
    EXPECT_EQ(took_over.term(), 2u);
    EXPECT_EQ(took_over.replica(), 2u);
    EXPECT_EQ(took_over.tick(), static_cast<std::uint64_t>(silent_from));
    // The object moved, and the standby has it where the leader does, to the bit.
    EXPECT_GT((wire::ObjectOf(of_leader).position - scene.object_start).norm(), 1e-4);
    EXPECT_EQ(wire::ObjectOf(took_over).position, wire::ObjectOf(of_leader).position);
    EXPECT_EQ(wire::ObjectOf(took_over).velocity, wire::ObjectOf(of_leader).velocity);
  }
}

}  // namespace
}  // namespace caging::testing
