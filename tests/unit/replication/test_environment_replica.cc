// The environment replicas' leadership (replication/environment_replica.h) through every case a realtime mission
// meets: a leader's periods, a standby following, coming in step, taking over, cut off, a leader gone, a replica
// away, and stale terms on either side. The clock is the test's.
#include "replication/environment_replica.h"

#include <gtest/gtest.h>

#include <cmath>

namespace caging::replication {
namespace {

using Action = EnvironmentReplica::Action;
using State = EnvironmentReplica::State;
using Clock = EnvironmentReplica::Clock;

constexpr double kDt = 0.01;

Clock::time_point At(double periods) {
  return Clock::time_point{} + std::chrono::seconds(1000) + std::chrono::nanoseconds(std::llround(periods * kDt * 1e9));
}

EnvironmentReplica::StandbyInputs LeadersOfPeriod(bool taken = false) {
  EnvironmentReplica::StandbyInputs in;
  in.have_leader = true;
  in.leaders_of_period = true;
  in.taken = taken;
  return in;
}

EnvironmentReplica::StandbyInputs LeaderLate(int periods_before, bool hears_robots = true) {
  EnvironmentReplica::StandbyInputs in;
  in.have_leader = true;
  in.leaders_of_period = false;
  in.hears_no_robot = !hears_robots;
  in.periods_before = periods_before;
  return in;
}

// A standby (replica 2) that heard leader replica 1 under term 1 and followed it for `periods` periods, at `t`.
EnvironmentReplica InStepStandby(int periods, double* t) {
  EnvironmentReplica standby(2, true, kDt, At(0));
  EXPECT_EQ(standby.HearReplica({1, 1}, At(0)), EnvironmentReplica::Heard::kKept);
  for (int k = 0; k < periods; ++k) {
    *t = k + 1;
    standby.RoundStarted(At(*t));
    standby.InputsTaken(At(*t));
    standby.HearReplica({1, 1}, At(*t));
    EXPECT_EQ(standby.StandbyPeriod(LeadersOfPeriod(), At(*t)).action, Action::kFollow) << k;
  }
  return standby;
}

TEST(EnvironmentReplica, ALeaderMeasuresEveryPeriodUnderTermOne) {
  EnvironmentReplica leader(1, false, kDt, At(0));
  EXPECT_EQ(leader.state(), State::kLeading);
  EXPECT_EQ(leader.term(), 0u);
  for (int k = 0; k < 3; ++k) EXPECT_EQ(leader.LeadPeriod().action, Action::kMeasure);
  EXPECT_EQ(leader.term(), 1u);
  EXPECT_EQ(leader.takeovers(), 0);
}

TEST(EnvironmentReplica, AStandbyThatNeverHeardALeaderNeverTakesOver) {
  EnvironmentReplica standby(2, true, kDt, At(0));
  EnvironmentReplica::StandbyInputs in;  // no leader
  for (double t = 1; t < 500; ++t) {
    standby.RoundStarted(At(t));
    standby.InputsTaken(At(t));
    EXPECT_EQ(standby.StandbyPeriod(in, At(t)).action, Action::kNothing);
  }
  EXPECT_FALSE(standby.leading());
}

TEST(EnvironmentReplica, AStandbyFollowsTheLeadersObjectAndIsInStepAfterTenPeriods) {
  double t = 0;
  EnvironmentReplica standby = InStepStandby(EnvironmentReplica::kInStepPeriods - 1, &t);
  EXPECT_EQ(standby.state(), State::kComingInStep);
  EXPECT_EQ(standby.StandbyPeriod(LeadersOfPeriod(/*taken=*/true), At(t + 1)).action, Action::kNothing);
  EXPECT_EQ(standby.state(), State::kInStep);  // a period taken already counts as in step
  EXPECT_EQ(standby.term(), 1u);
  EXPECT_FALSE(standby.leading());
}

TEST(EnvironmentReplica, AnInStepStandbyTakesOverTheFirstPeriodTheLeadersObjectDoesNotCome) {
  double t = 0;
  EnvironmentReplica standby = InStepStandby(EnvironmentReplica::kInStepPeriods, &t);
  ASSERT_EQ(standby.state(), State::kInStep);
  const EnvironmentReplica::Decision d = standby.StandbyPeriod(LeaderLate(1), At(t + 1));
  EXPECT_EQ(d.action, Action::kTakeOver);
  EXPECT_EQ(d.periods, 1);  // the object from the leader's newest, brought on over the period since
  EXPECT_FALSE(d.leader_gone);
  EXPECT_TRUE(standby.leading());
  EXPECT_EQ(standby.term(), 2u);
  EXPECT_EQ(standby.takeovers(), 1);
  EXPECT_EQ(standby.LeadPeriod().action, Action::kMeasure);
  EXPECT_EQ(standby.term(), 2u);
}

TEST(EnvironmentReplica, AStandbyComingInStepCatchesUpWithALateLeaderAndStartsOverOnAnOlderObject) {
  double t = 0;
  EnvironmentReplica standby = InStepStandby(3, &t);
  EnvironmentReplica::Decision d = standby.StandbyPeriod(LeaderLate(1), At(t + 1));
  EXPECT_EQ(d.action, Action::kCatchUp);
  EXPECT_EQ(d.periods, 1);
  EXPECT_FALSE(standby.leading());
  // Six more in step: ten in a row counting the catch-up.
  for (int k = 0; k < 6; ++k) {
    EXPECT_EQ(standby.StandbyPeriod(LeadersOfPeriod(), At(t + 2 + k)).action, Action::kFollow);
  }
  EXPECT_EQ(standby.state(), State::kInStep);
  // An older object resets the count.
  EnvironmentReplica fresh = InStepStandby(3, &t);
  d = fresh.StandbyPeriod(LeaderLate(2), At(t + 1));
  EXPECT_EQ(d.action, Action::kStartOver);
  EXPECT_EQ(d.periods, 2);
  EXPECT_EQ(fresh.state(), State::kComingInStep);
  EXPECT_EQ(fresh.StandbyPeriod(LeaderLate(1), At(t + 2)).action, Action::kCatchUp);  // 1 in step, not 5
  for (int k = 0; k < EnvironmentReplica::kInStepPeriods - 2; ++k) {
    fresh.StandbyPeriod(LeadersOfPeriod(), At(t + 3 + k));
  }
  EXPECT_EQ(fresh.state(), State::kComingInStep);
}

TEST(EnvironmentReplica, AStandbyCutOffFromTheRobotsDoesNotTakeOverAndSaysSoOnce) {
  double t = 0;
  EnvironmentReplica standby = InStepStandby(EnvironmentReplica::kInStepPeriods + 5, &t);
  EnvironmentReplica::Decision d = standby.StandbyPeriod(LeaderLate(1, /*hears_robots=*/false), At(t + 1));
  EXPECT_EQ(d.action, Action::kNothing);
  EXPECT_TRUE(d.entered_cut_off);
  EXPECT_EQ(standby.state(), State::kCutOff);
  for (int k = 2; k < 100; ++k) {
    d = standby.StandbyPeriod(LeaderLate(k, false), At(t + k));
    EXPECT_EQ(d.action, Action::kNothing);
    EXPECT_FALSE(d.entered_cut_off);
  }
  EXPECT_FALSE(standby.leading());
  // Heard again: it follows, and is out of step (the cut-off reset the count).
  EXPECT_EQ(standby.HearReplica({1, 1}, At(t + 100)), EnvironmentReplica::Heard::kKept);
  EXPECT_EQ(standby.StandbyPeriod(LeadersOfPeriod(), At(t + 100)).action, Action::kFollow);
  EXPECT_EQ(standby.state(), State::kComingInStep);
  // The robots heard but not the leader, while not in step: it catches up rather than take over.
  EXPECT_EQ(standby.StandbyPeriod(LeaderLate(1), At(t + 101)).action, Action::kCatchUp);
}

TEST(EnvironmentReplica, AStandbyNotInStepTakesOverFromALeaderSilentForTwentyPeriodsWithTheObjectWhereItStood) {
  double t = 0;
  EnvironmentReplica standby = InStepStandby(2, &t);
  const double last_heard = t;
  // The leader's newest is ever older; the standby is out of step (kStartOver) until the leader is gone.
  for (int k = 1;; ++k) {
    const double now = t + k;
    const EnvironmentReplica::Decision d = standby.StandbyPeriod(LeaderLate(k + 1), At(now));
    if (now - last_heard < EnvironmentReplica::kLeaderGonePeriods) {
      ASSERT_EQ(d.action, Action::kStartOver) << k;
      continue;
    }
    EXPECT_EQ(d.action, Action::kTakeOver);
    EXPECT_TRUE(d.leader_gone);
    EXPECT_EQ(d.periods, 0);  // nobody measured meanwhile: the object stood still
    EXPECT_NEAR(d.silent_periods, EnvironmentReplica::kLeaderGonePeriods, 1e-9);
    break;
  }
  EXPECT_TRUE(standby.leading());
  EXPECT_EQ(standby.term(), 2u);
}

TEST(EnvironmentReplica, AStandbyThatWasAwayIsOutOfStepAndCountsTheLeadersSilenceFromItsReturn) {
  double t = 0;
  EnvironmentReplica standby = InStepStandby(EnvironmentReplica::kInStepPeriods + 5, &t);
  ASSERT_EQ(standby.state(), State::kInStep);
  // Stopped for 50 periods: the leader's newest is 50 periods old when it looks again.
  const double back = t + 50;
  standby.RoundStarted(At(back));
  standby.InputsTaken(At(back));
  EXPECT_EQ(standby.state(), State::kComingInStep);
  const EnvironmentReplica::Decision d = standby.StandbyPeriod(LeaderLate(50), At(back));
  EXPECT_EQ(d.action, Action::kStartOver);  // not a takeover: neither in step nor the leader gone (counted anew)
  EXPECT_FALSE(standby.leading());
  // Rounds 2.5 periods apart or less are not away.
  EnvironmentReplica other = InStepStandby(EnvironmentReplica::kInStepPeriods + 5, &t);
  other.RoundStarted(At(t + 2.4));
  other.InputsTaken(At(t + 2.4));
  EXPECT_EQ(other.state(), State::kInStep);
}

TEST(EnvironmentReplica, ALeaderStepsBackForAReplicaAheadAndIgnoresOnesBehind) {
  EnvironmentReplica leader(2, false, kDt, At(0));
  leader.LeadPeriod();                                       // term 1, replica 2
  EXPECT_EQ(leader.HearReplica({1, 3}, At(1)), EnvironmentReplica::Heard::kIgnored);  // same term, higher number
  EXPECT_EQ(leader.HearReplica({0, 1}, At(1)), EnvironmentReplica::Heard::kIgnored);  // an older term
  EXPECT_TRUE(leader.leading());
  EXPECT_EQ(leader.HearReplica({1, 1}, At(2)), EnvironmentReplica::Heard::kSteppedBack);  // same term, lower number
  EXPECT_FALSE(leader.leading());
  EXPECT_EQ(leader.term(), 1u);
}

TEST(EnvironmentReplica, AFormerLeaderBackFromAFreezeHandsOverToTheStandbyThatReplacedIt) {
  // Replica 1 led under term 1 and froze; replica 2 took over under term 2.
  double t = 0;
  EnvironmentReplica standby = InStepStandby(EnvironmentReplica::kInStepPeriods, &t);
  ASSERT_EQ(standby.StandbyPeriod(LeaderLate(1), At(t + 1)).action, Action::kTakeOver);
  EnvironmentReplica old_leader(1, false, kDt, At(0));
  old_leader.LeadPeriod();
  // The old leader comes back and publishes under term 1: the new one ignores it and leads on.
  EXPECT_EQ(standby.HearReplica({1, 1}, At(t + 2)), EnvironmentReplica::Heard::kIgnored);
  EXPECT_TRUE(standby.leading());
  // The old leader hears term 2 and steps back; it then follows term 2's measurements.
  EXPECT_EQ(old_leader.HearReplica({2, 2}, At(t + 2)), EnvironmentReplica::Heard::kSteppedBack);
  EXPECT_EQ(old_leader.term(), 2u);
  EXPECT_EQ(old_leader.HearReplica({2, 2}, At(t + 3)), EnvironmentReplica::Heard::kKept);
  EXPECT_EQ(old_leader.HearReplica({1, 1}, At(t + 3)), EnvironmentReplica::Heard::kIgnored);  // its own old term
  EXPECT_EQ(old_leader.StandbyPeriod(LeadersOfPeriod(), At(t + 3)).action, Action::kFollow);
}

TEST(EnvironmentReplica, StatesAreNamed) {
  EXPECT_STREQ(StateName(State::kLeading), "leading");
  EXPECT_STREQ(StateName(State::kComingInStep), "coming in step");
  EXPECT_STREQ(StateName(State::kInStep), "in step");
  EXPECT_STREQ(StateName(State::kCutOff), "cut off");
}

}  // namespace
}  // namespace caging::replication
