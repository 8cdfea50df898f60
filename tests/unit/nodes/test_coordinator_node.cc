// The coordinator node: what it controls from, what it sends, and in realtime whom it finds missing, and when a
// standby takes over.
#include <gtest/gtest.h>

#include "node_harness.h"
#include "nodes/coordinator_node.h"

namespace caging::testing {
namespace {

using nodes::CoordinatorNode;
using Clock = std::chrono::steady_clock;
using Progress = CoordinatorNode::Progress;

CoordinatorNode::Options NodeOptions(wire::Mode mode, std::uint32_t id = 1, bool standby = false) {
  CoordinatorNode::Options o;
  o.agent = AgentKind::kDtmc;
  o.seed = 1;
  o.id = id;
  o.mode = mode;
  o.standby = standby;
  return o;
}

class CoordinatorNodeTest : public ::testing::Test {
 protected:
  explicit CoordinatorNodeTest(wire::Mode mode = wire::Mode::kLockstep)
      : scene_(PaperScene()), team_(StartingTeam(scene_)),
        coordinator_(scene_, NodeOptions(mode), out_.transport, t0_) {}

  // The measurement of period `tick`, every robot's state new (stamped by the period) unless listed in `stuck`.
  msg::TeamMeasurement Measurement(std::uint64_t tick, const std::vector<int>& stuck = {}, std::uint32_t term = 1) {
    std::vector<std::uint64_t> stamps(static_cast<size_t>(scene_.robots()), 1000 * (tick + 1));
    for (int i : stuck) stamps[static_cast<size_t>(i)] = 1000;
    return MeasurementOf(scene_, team_, tick, stamps, 1, term);
  }
  Clock::time_point Boundary(int k) const { return t0_ + k * std::chrono::milliseconds(10); }

  Scene scene_;
  TeamState team_;
  const Clock::time_point t0_ = Clock::now();
  RecordingTransport out_;
  CoordinatorNode coordinator_;
};

TEST_F(CoordinatorNodeTest, ControlsAPeriodFromItsMeasurementAndSendsTheCommandAndTheStatus) {
  coordinator_.Receive(Measurement(5), t0_);  // not this period's
  EXPECT_TRUE(out_.Delivered().commands.empty());
  coordinator_.Receive(Measurement(0), t0_);
  const Sent& sent = out_.Delivered();
  ASSERT_EQ(sent.commands.size(), 1u);
  ASSERT_EQ(sent.statuses.size(), 1u);
  const msg::TeamCommand& c = sent.commands[0];
  EXPECT_EQ(c.tick(), 0u);
  EXPECT_EQ(c.coordinator_id(), 1u);
  EXPECT_EQ(c.coordinator_term(), 1u);
  EXPECT_FALSE(c.safe_stop());
  EXPECT_EQ(wire::WhatIsWrong(c, scene_.robots()), nullptr);
  // The status reports what was computed and what it was computed from.
  const msg::StepStatus& s = sent.statuses[0];
  EXPECT_EQ(s.tick(), 0u);
  EXPECT_EQ(s.phase(), static_cast<std::uint8_t>(PhaseId::kFormation));
  EXPECT_EQ(s.wheel_torques(), c.wheel_torques());
  EXPECT_EQ(s.state_ticks(), std::vector<std::uint64_t>(static_cast<size_t>(scene_.robots()), 0));
  EXPECT_EQ(coordinator_.tick(), 1u);
}

TEST_F(CoordinatorNodeTest, RejectsAMeasurementItCannotUseAndSendsNothingForIt) {
  msg::TeamMeasurement short_one = Measurement(0);
  short_one.states().pop_back();
  coordinator_.Receive(short_one, t0_);
  msg::TeamMeasurement nan = Measurement(0);
  nan.proximities()[1].distance_m(std::nan(""));
  coordinator_.Receive(nan, t0_);
  EXPECT_TRUE(out_.Delivered().commands.empty());
  EXPECT_EQ(coordinator_.figures().rejected_measurements, 2);
}

TEST_F(CoordinatorNodeTest, ListensToTheEnvironmentReplicaAheadOnly) {
  coordinator_.Receive(Measurement(0, {}, 2), t0_);  // a replica that took over under term 2
  coordinator_.Receive(Measurement(1, {}, 1), t0_);  // the one it replaced
  EXPECT_EQ(out_.Delivered().commands.size(), 1u);
  coordinator_.Receive(Measurement(1, {}, 2), t0_);
  EXPECT_EQ(out_.Delivered().commands.size(), 2u);
}

class RealtimeCoordinatorNodeTest : public CoordinatorNodeTest {
 protected:
  RealtimeCoordinatorNodeTest() : CoordinatorNodeTest(wire::Mode::kRealtime) {}
};

TEST_F(RealtimeCoordinatorNodeTest, HoldsThePeriodsARobotIsSilentInAndSaysWho) {
  // Robot 1's state is the same in every measurement from period 1 on: missing from its third repeat.
  for (int k = 0; k < 5; ++k) {
    coordinator_.Receive(Measurement(k, k > 0 ? std::vector<int>{1} : std::vector<int>{}), Boundary(k));
    ASSERT_EQ(coordinator_.RunPeriod(Boundary(k), Boundary(k) + std::chrono::milliseconds(1)), Progress::kRunning);
  }
  const Sent& sent = out_.Delivered();
  ASSERT_EQ(sent.statuses.size(), 5u);
  for (int k = 0; k < 3; ++k) EXPECT_TRUE(sent.statuses[k].missing_robots().empty()) << k;
  for (int k = 3; k < 5; ++k) {
    EXPECT_TRUE(sent.statuses[k].held()) << k;
    EXPECT_EQ(sent.statuses[k].missing_robots(), std::vector<std::int32_t>{1}) << k;
    EXPECT_TRUE(sent.commands[k].safe_stop()) << k;
  }
  EXPECT_EQ(coordinator_.figures().held_periods, 2);
}

TEST_F(RealtimeCoordinatorNodeTest, HoldsOnceTheEnvironmentIsSilentForMoreThanThreePeriods) {
  // Its one measurement came 1 ms into period 0; each period is run 2 ms into it.
  const auto ms = std::chrono::milliseconds(1);
  coordinator_.Receive(Measurement(0), Boundary(0) + ms);
  for (int k = 0; k < 6; ++k) coordinator_.RunPeriod(Boundary(k), Boundary(k) + 2 * ms);
  const Sent& sent = out_.Delivered();
  ASSERT_EQ(sent.statuses.size(), 6u);
  for (int k = 0; k < 3; ++k) EXPECT_FALSE(sent.statuses[k].environment_missing()) << k;  // up to 21 ms after it
  for (int k = 3; k < 6; ++k) {  // 31 ms after it and on
    EXPECT_TRUE(sent.statuses[k].environment_missing()) << k;
    EXPECT_TRUE(sent.statuses[k].held()) << k;
  }
  // The periods controlled with the newest measurement rather than the period's are counted.
  EXPECT_EQ(coordinator_.figures().stale_measurement_periods, 2);
}

TEST(CoordinatorReplicas, AStandbyTakesOverWhenTheLeaderFallsSilentAndLeadsUnderAHigherTerm) {
  const Scene scene = PaperScene();
  const TeamState team = StartingTeam(scene);
  const Clock::time_point t0 = Clock::now();
  const auto boundary = [&](int k) { return t0 + k * std::chrono::milliseconds(10); };
  RecordingTransport leader_out, standby_out;
  CoordinatorNode leader(scene, NodeOptions(wire::Mode::kRealtime, 1), leader_out.transport, t0);
  CoordinatorNode standby(scene, NodeOptions(wire::Mode::kRealtime, 2, true), standby_out.transport, t0);
  const int silent_from = 10;
  for (int k = 0; k < silent_from + 6; ++k) {
    const msg::TeamMeasurement m =
        MeasurementOf(scene, team, k, std::vector<std::uint64_t>(static_cast<size_t>(scene.robots()), 1000 * (k + 1)));
    const auto now = boundary(k) + std::chrono::milliseconds(1);
    for (CoordinatorNode* c : {&leader, &standby}) c->Receive(m, now);
    if (k < silent_from) {
      leader.RunPeriod(boundary(k), now);
      for (const msg::StepStatus& s : leader_out.Delivered().statuses) standby.Receive(s, now);
      leader_out.sent.statuses.clear();
    }
    standby.RunPeriod(boundary(k), now + std::chrono::milliseconds(1));
    if (k < silent_from) {
      EXPECT_TRUE(standby_out.Delivered().commands.empty()) << "the standby commanded at " << k;
    }
  }
  const Sent& sent = standby_out.Delivered();
  ASSERT_FALSE(sent.commands.empty()) << "no takeover";
  EXPECT_FALSE(standby.following());
  EXPECT_EQ(standby.takeovers(), 1);
  EXPECT_EQ(sent.commands.back().coordinator_id(), 2u);
  EXPECT_EQ(sent.commands.back().coordinator_term(), 2u);
  // With the mission's clock: the periods since the leader's last status, the gap's logged as held.
  EXPECT_EQ(sent.statuses.back().tick(), static_cast<std::uint64_t>(silent_from + 5));
  EXPECT_TRUE(sent.statuses.front().held());
  // The leader, back, hears the standby's status ahead of it and steps back.
  for (const msg::StepStatus& s : sent.statuses) leader.Receive(s, boundary(silent_from + 6));
  EXPECT_TRUE(leader.following());
}

}  // namespace
}  // namespace caging::testing
