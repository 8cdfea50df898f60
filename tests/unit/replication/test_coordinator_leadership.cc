// The coordinators' leadership (replication/coordinator_leadership.h) through every case a realtime mission meets:
// a standby following, taking over from a silent leader, cut off from the robots, its own stall, the mission's end,
// a leader that comes back and steps back, and stale terms. The clock is the test's.
#include "replication/coordinator_leadership.h"

#include <gtest/gtest.h>

#include <cmath>

namespace caging::replication {
namespace {

using Heard = CoordinatorLeadership::Heard;
using State = CoordinatorLeadership::State;
using Step = CoordinatorLeadership::Step;
using Clock = CoordinatorLeadership::Clock;

constexpr double kDt = 0.01;

Clock::time_point At(double periods) {
  return Clock::time_point{} + std::chrono::seconds(1000) + std::chrono::nanoseconds(std::llround(periods * kDt * 1e9));
}

// The environment as heard at `periods`, with a robot's new state in it.
CoordinatorLeadership::EnvironmentHeard MeasuredAt(double periods, bool robots_heard = true) {
  CoordinatorLeadership::EnvironmentHeard heard;
  heard.measurement = At(periods);
  heard.robots_heard = robots_heard;
  return heard;
}

// Standby 2 that heard leader 1 (term 1) every period up to `periods`, iterating each period.
CoordinatorLeadership FollowingStandby(int periods) {
  CoordinatorLeadership standby(2, true, kDt, At(0));
  for (int k = 0; k <= periods; ++k) {
    standby.Iteration(At(k));
    EXPECT_EQ(standby.HearStatus({1, 1}, static_cast<std::uint64_t>(k), false, At(k)), Heard::kNewest) << k;
    EXPECT_EQ(standby.StandbyPeriod(MeasuredAt(k), At(k)).step, Step::kFollow) << k;
  }
  return standby;
}

TEST(CoordinatorLeadership, ALeaderLeadsUnderTermOneAndAStandbyUnderNone) {
  const CoordinatorLeadership leader(1, false, kDt, At(0));
  EXPECT_EQ(leader.state(), State::kLeading);
  EXPECT_EQ(leader.lead().term, 1u);
  EXPECT_EQ(leader.lead().member, 1u);
  const CoordinatorLeadership standby(2, true, kDt, At(0));
  EXPECT_EQ(standby.state(), State::kFollowing);
  EXPECT_EQ(standby.lead().term, 0u);
}

TEST(CoordinatorLeadership, AStandbyThatNeverHeardALeaderNeverTakesOver) {
  CoordinatorLeadership standby(2, true, kDt, At(0));
  for (int k = 0; k < 500; ++k) {
    standby.Iteration(At(k));
    EXPECT_EQ(standby.StandbyPeriod(MeasuredAt(k), At(k)).step, Step::kFollow);
  }
  EXPECT_TRUE(standby.following());
}

TEST(CoordinatorLeadership, TheNewestStatusOfTheLeaderIsKeptAndOlderOrBehindOnesAreNot) {
  CoordinatorLeadership standby = FollowingStandby(5);
  EXPECT_EQ(standby.HearStatus({1, 1}, 4, false, At(6)), Heard::kHeard);   // an older tick: alive, not newer
  EXPECT_EQ(standby.HearStatus({1, 3}, 9, false, At(6)), Heard::kBehind);  // same term, a higher id
  EXPECT_EQ(standby.HearStatus({2, 3}, 1, false, At(6)), Heard::kNewest);  // a higher term, whatever its tick
  EXPECT_EQ(standby.HearStatus({1, 1}, 7, false, At(6)), Heard::kBehind);  // the one it replaced
}

TEST(CoordinatorLeadership, AStandbyTakesOverFromALeaderSilentForMoreThanThreePeriodsUnderTheNextTerm) {
  CoordinatorLeadership standby = FollowingStandby(10);  // the leader's last status at period 10
  for (int k = 11; k <= 13; ++k) {
    standby.Iteration(At(k));
    EXPECT_EQ(standby.StandbyPeriod(MeasuredAt(k), At(k)).step, Step::kFollow) << k;  // 3 periods: not yet
  }
  standby.Iteration(At(13.5));
  const CoordinatorLeadership::StandbyDecision d = standby.StandbyPeriod(MeasuredAt(13.5), At(13.5));
  EXPECT_EQ(d.step, Step::kTakeOver);
  EXPECT_EQ(d.leader_silent_for, At(13.5) - At(10));
  EXPECT_EQ(standby.state(), State::kLeading);
  EXPECT_EQ(standby.lead().term, 2u);
  EXPECT_EQ(standby.lead().member, 2u);
  EXPECT_EQ(standby.takeovers(), 1);
}

TEST(CoordinatorLeadership, AStandbyThatHearsNeitherTheLeaderNorTheRobotsIsCutOffAndDoesNotTakeOver) {
  // The link to everyone is cut after period 10: no measurement after the leader's last status.
  CoordinatorLeadership standby = FollowingStandby(10);
  bool said = false;
  for (int k = 11; k < 200; ++k) {
    standby.Iteration(At(k));
    const CoordinatorLeadership::StandbyDecision d = standby.StandbyPeriod(MeasuredAt(10), At(k));
    EXPECT_NE(d.step, Step::kTakeOver) << k;
    if (d.entered_cut_off) {
      EXPECT_FALSE(said) << "said twice";
      said = true;
    }
  }
  EXPECT_TRUE(said);
  EXPECT_EQ(standby.state(), State::kCutOff);
  // Measurements that came within a period of the leader's last status, or whose robots are all unheard, do not
  // tell a silent leader from a cut link either.
  CoordinatorLeadership other = FollowingStandby(10);
  for (int k = 11; k <= 14; ++k) other.Iteration(At(k));
  EXPECT_EQ(other.StandbyPeriod(MeasuredAt(11), At(14)).step, Step::kCutOff);
  CoordinatorLeadership third = FollowingStandby(10);
  for (int k = 11; k <= 14; ++k) third.Iteration(At(k));
  EXPECT_EQ(third.StandbyPeriod(MeasuredAt(13.9, /*robots_heard=*/false), At(14)).step, Step::kCutOff);
  // Heard again: it follows, and takes over on the next silence as any standby.
  EXPECT_EQ(standby.HearStatus({1, 1}, 200, false, At(200)), Heard::kNewest);
  EXPECT_EQ(standby.StandbyPeriod(MeasuredAt(200), At(200)).step, Step::kFollow);
  EXPECT_EQ(standby.state(), State::kFollowing);
  for (int k = 201; k <= 204; ++k) standby.Iteration(At(k));
  EXPECT_EQ(standby.StandbyPeriod(MeasuredAt(204), At(204)).step, Step::kTakeOver);
}

TEST(CoordinatorLeadership, SilenceIsCountedFromTheEndOfTheStandbysOwnStall) {
  CoordinatorLeadership standby = FollowingStandby(10);
  // This process was held up for 30 periods: the leader looks silent, but its statuses may be waiting to be taken.
  standby.Iteration(At(40));
  EXPECT_EQ(standby.StandbyPeriod(MeasuredAt(40), At(40)).step, Step::kFollow);
  EXPECT_FALSE(standby.Silent(At(10), At(43)));
  EXPECT_TRUE(standby.Silent(At(10), At(43.5)));
  standby.Iteration(At(41));
  standby.Iteration(At(42));
  standby.Iteration(At(43.5));
  EXPECT_EQ(standby.StandbyPeriod(MeasuredAt(43.5), At(43.5)).step, Step::kTakeOver);
}

TEST(CoordinatorLeadership, TheLeadersEndEndsTheStandbyButNotAnEndFromACoordinatorItReplaced) {
  CoordinatorLeadership standby = FollowingStandby(5);
  EXPECT_EQ(standby.HearStatus({2, 3}, 6, false, At(6)), Heard::kNewest);  // coordinator 3 took over, term 2
  EXPECT_EQ(standby.HearStatus({1, 1}, 7, true, At(7)), Heard::kBehind);   // the old leader's end
  EXPECT_EQ(standby.StandbyPeriod(MeasuredAt(7), At(7)).step, Step::kFollow);
  EXPECT_EQ(standby.HearStatus({2, 3}, 8, true, At(8)), Heard::kEnd);
  EXPECT_EQ(standby.StandbyPeriod(MeasuredAt(8), At(8)).step, Step::kEnd);
  EXPECT_EQ(standby.state(), State::kEnded);
}

TEST(CoordinatorLeadership, ALeaderBackFromAFreezeStepsBackForTheOneThatReplacedItAndIgnoresStaleTerms) {
  CoordinatorLeadership leader(1, false, kDt, At(0));
  EXPECT_EQ(leader.HearStatus({0, 2}, 5, false, At(5)), Heard::kNewest);  // a standby's (term 0): behind this one
  EXPECT_EQ(leader.state(), State::kLeading);
  EXPECT_EQ(leader.HearStatus({1, 2}, 6, false, At(6)), Heard::kNewest);  // same term, a higher id: behind
  EXPECT_EQ(leader.state(), State::kLeading);
  EXPECT_EQ(leader.HearStatus({2, 2}, 3, false, At(7)), Heard::kSteppedBack);  // a higher term, an older tick
  EXPECT_EQ(leader.state(), State::kFollowing);
  EXPECT_EQ(leader.lead().term, 1u);  // its own term stays: it is behind
  EXPECT_EQ(leader.HearStatus({1, 2}, 9, false, At(8)), Heard::kBehind);
  // It follows the new leader as a standby would, and takes over again from it under term 3.
  for (int k = 1; k <= 11; ++k) leader.Iteration(At(k));
  leader.Iteration(At(11.5));
  EXPECT_EQ(leader.StandbyPeriod(MeasuredAt(11.5), At(11.5)).step, Step::kTakeOver);
  EXPECT_EQ(leader.lead().term, 3u);
}

TEST(CoordinatorLeadership, ARestartedCoordinatorLeadsUnderTheTermItSaved) {
  CoordinatorLeadership restarted(1, false, kDt, At(0));
  restarted.ResumeTerm(4);
  EXPECT_EQ(restarted.lead().term, 4u);
  EXPECT_EQ(restarted.HearStatus({3, 2}, 100, false, At(1)), Heard::kNewest);  // an older term: no step back
  EXPECT_EQ(restarted.state(), State::kLeading);
}

TEST(CoordinatorLeadership, StatesAreNamed) {
  EXPECT_STREQ(StateName(State::kLeading), "leading");
  EXPECT_STREQ(StateName(State::kFollowing), "following");
  EXPECT_STREQ(StateName(State::kCutOff), "cut off");
  EXPECT_STREQ(StateName(State::kEnded), "ended");
}

}  // namespace
}  // namespace caging::replication
