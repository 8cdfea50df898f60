// The robot node: which commands it applies and which it rejects, and what it does without one.
#include <gtest/gtest.h>

#include <cmath>

#include "caging/plant/physics.h"
#include "node_harness.h"
#include "nodes/robot_node.h"

namespace caging::testing {
namespace {

using nodes::RobotNode;

class RobotNodeTest : public ::testing::Test {
 protected:
  // Robot 0 of the paper's scene, accepting coordinators 1 and 2.
  explicit RobotNodeTest(wire::Mode mode = wire::Mode::kLockstep)
      : scene_(PaperScene()), robot_(scene_, 0, {1, 2}, mode, "", out_.transport) {}

  // A team command for `tick` from `coordinator` under `term`: robot 0 told `torque` on its first wheel (and minus
  // it on its third) and pushed by (10, -5) N, the others `others`; answering the state last published.
  msg::TeamCommand Command(std::uint64_t tick, std::uint32_t coordinator, double torque, std::uint32_t term = 2,
                           double others = 0.0, int team = 0) {
    if (team == 0) team = scene_.robots();
    msg::TeamCommand c;
    c.tick(tick);
    c.coordinator_id(coordinator);
    c.coordinator_term(term);
    c.wheel_torques(std::vector<double>(3 * team, others));
    c.wheel_torques()[0] = torque;
    c.wheel_torques()[2] = -torque;
    const Sent& sent = out_.Delivered();
    const std::uint64_t answered = sent.states.empty() ? 0 : sent.states.back().stamp_ns();
    c.state_stamps_ns(std::vector<std::uint64_t>(team, answered));
    Eigen::VectorXd contact = Eigen::VectorXd::Zero(3 * team);
    contact.head<2>() = Eigen::Vector2d(10, -5);
    wire::SetWorld(ObjectState{scene_.object_start, Eigen::Vector2d::Zero()}, contact, &c);
    return c;
  }

  Scene scene_;
  RecordingTransport out_;
  RobotNode robot_;
};

TEST_F(RobotNodeTest, AppliesTheValidCommandOfItsPeriodAndPublishesTheNextState) {
  robot_.PublishState(0);
  ASSERT_EQ(out_.Delivered().states.size(), 1u);
  robot_.Receive(Command(0, 1, 0.25));
  const Sent& sent = out_.Delivered();
  ASSERT_EQ(sent.states.size(), 2u);
  const msg::RobotState& next = sent.states.back();
  EXPECT_EQ(next.tick(), 1u);
  EXPECT_EQ(next.applied_wheel_torques()[0], 0.25);
  EXPECT_EQ(next.applied_wheel_torques()[2], -0.25);
  EXPECT_EQ(next.coordinator_id(), 1u);
  EXPECT_EQ(next.coordinator_term(), 2u);
  // Exactly that command's torques and contact force over the period, from where the robot started.
  Eigen::Vector3d q = scene_.robot_start[0], qdot = Eigen::Vector3d::Zero();
  AdvanceRobot(RobotinoModel(scene_.robot), scene_.dt_s, scene_.contact.substeps, Eigen::Vector3d(0.25, 0, -0.25),
               Eigen::Vector2d(10, -5), q, qdot);
  for (int k = 0; k < 3; ++k) {
    EXPECT_EQ(next.q()[k], q(k)) << k;
    EXPECT_EQ(next.qdot()[k], qdot(k)) << k;
  }
  EXPECT_EQ(robot_.figures().rejected, 0);
}

TEST_F(RobotNodeTest, ClipsTheTorqueToWhatAWheelGives) {
  robot_.PublishState(0);
  robot_.Receive(Command(0, 1, 1e6));
  const Sent& sent = out_.Delivered();
  ASSERT_EQ(sent.states.size(), 2u);
  EXPECT_LT(sent.states.back().applied_wheel_torques()[0], 1e6);
  EXPECT_EQ(sent.states.back().applied_wheel_torques()[0],
            RobotinoModel(scene_.robot).ClipWheelTorques(Eigen::Vector3d(1e6, 0, -1e6)).x());
}

TEST_F(RobotNodeTest, RejectsEveryCommandItMayNotApplyAndAppliesNoneOfThem) {
  robot_.PublishState(0);
  msg::TeamCommand nan_torque = Command(0, 1, 0.5, 2, std::nan(""));
  msg::TeamCommand nan_contact = Command(0, 1, 0.5);
  nan_contact.contact_force()[3] = std::nan("");
  msg::TeamCommand nan_object = Command(0, 1, 0.5);
  nan_object.object_velocity()[1] = INFINITY;
  for (const msg::TeamCommand& c : {nan_torque, nan_contact, nan_object,
                                    Command(0, 1, 0.5, 2, 0.0, scene_.robots() + 1),  // another team
                                    Command(0, 9, 0.5),                               // another coordinator
                                    Command(5, 1, 0.5)}) {                            // another tick
    robot_.Receive(c);
  }
  EXPECT_EQ(out_.Delivered().states.size(), 1u) << "a rejected command was applied";
  EXPECT_EQ(robot_.figures().rejected, 6);
  EXPECT_EQ(robot_.figures().ticks, 0);
  robot_.Receive(Command(0, 1, 0.25));
  EXPECT_EQ(out_.Delivered().states.size(), 2u);
  EXPECT_EQ(out_.sent.states.back().applied_wheel_torques()[0], 0.25);
}

TEST_F(RobotNodeTest, FollowsAStandbyThatTookOverAndNeverTheOneItReplaced) {
  robot_.PublishState(0);
  robot_.Receive(Command(0, 1, 0.1, 1));  // coordinator 1, term 1
  ASSERT_EQ(out_.Delivered().states.size(), 2u);
  // Coordinator 2 took over under term 2, its clock a period behind: followed from its first command on.
  robot_.Receive(Command(0, 2, 0.2, 2));
  ASSERT_EQ(out_.Delivered().states.size(), 3u);
  EXPECT_EQ(out_.sent.states.back().applied_wheel_torques()[0], 0.2);
  EXPECT_EQ(out_.sent.states.back().coordinator_id(), 2u);
  EXPECT_EQ(robot_.figures().coordinator_switches, 1);
  // Coordinator 1 comes back, not knowing it was replaced: neither its commands nor its end are taken.
  robot_.Receive(Command(2, 1, 0.3, 1));
  msg::TeamCommand stale_end = Command(2, 1, 0.0, 1);
  stale_end.finished(true);
  robot_.Receive(stale_end);
  EXPECT_FALSE(robot_.finished());
  EXPECT_EQ(out_.Delivered().states.size(), 3u);
  EXPECT_EQ(robot_.figures().rejected, 2);
}

TEST_F(RobotNodeTest, TheEndOfTheMissionComesOnlyFromAKnownCoordinator) {
  robot_.PublishState(0);
  msg::TeamCommand end = Command(7, 9, 0.0);
  end.finished(true);
  robot_.Receive(end);
  EXPECT_FALSE(robot_.finished());
  end.coordinator_id(1);
  robot_.Receive(end);  // for whatever tick
  EXPECT_TRUE(robot_.finished());
}

class RealtimeRobotNodeTest : public RobotNodeTest {
 protected:
  RealtimeRobotNodeTest() : RobotNodeTest(wire::Mode::kRealtime) {}
};

TEST_F(RealtimeRobotNodeTest, GoesOnWithItsCommandForThreePeriodsThenBrakesToRest) {
  robot_.PublishState(0);
  robot_.Receive(Command(0, 1, 0.5));
  EXPECT_TRUE(robot_.answered());
  robot_.RunPeriod();
  // No command for the next periods (the coordinator gone): the newest goes on for kStalePeriods, then a stop.
  for (std::uint64_t tick = 1; tick <= RobotNode::kStalePeriods + 2; ++tick) {
    robot_.PublishState(tick);
    robot_.RunPeriod();
  }
  robot_.PublishState(RobotNode::kStalePeriods + 3);
  const Sent& sent = out_.Delivered();
  for (std::uint64_t tick = 1; tick <= RobotNode::kStalePeriods + 1; ++tick) {
    EXPECT_EQ(sent.states[tick].applied_wheel_torques()[0], 0.5) << tick;
    EXPECT_FALSE(sent.states[tick].holding()) << tick;
  }
  EXPECT_TRUE(sent.states[RobotNode::kStalePeriods + 2].holding());
  EXPECT_NE(sent.states[RobotNode::kStalePeriods + 2].applied_wheel_torques()[0], 0.5);
  EXPECT_EQ(robot_.figures().stale_periods, 2);
  // Without a command answering its state, it worked out its contact itself.
  EXPECT_EQ(robot_.figures().own_contact_periods, RobotNode::kStalePeriods + 2);
}

TEST_F(RealtimeRobotNodeTest, HoldsASafeStopWhenTheCoordinatorSaysSo) {
  robot_.PublishState(0);
  msg::TeamCommand stop = Command(0, 1, 0.5);
  stop.safe_stop(true);
  robot_.Receive(stop);
  robot_.RunPeriod();
  robot_.PublishState(1);
  EXPECT_TRUE(out_.Delivered().states.back().holding());
  EXPECT_EQ(robot_.figures().safe_stop_periods, 1);
  EXPECT_EQ(robot_.figures().stale_periods, 0);
}

TEST_F(RealtimeRobotNodeTest, TakesTheNewestCommandAndNeverAnOlderOne) {
  robot_.PublishState(0);
  robot_.Receive(Command(4, 1, 0.4));
  robot_.Receive(Command(3, 1, 0.3));  // older than the one taken
  EXPECT_EQ(robot_.figures().rejected, 1);
  robot_.RunPeriod();
  robot_.PublishState(1);
  EXPECT_EQ(out_.Delivered().states.back().applied_wheel_torques()[0], 0.4);
}

}  // namespace
}  // namespace caging::testing
