// Unit tests of the launcher's fault tracker (services/launch/fault_tracker.h): injected, detected and recovered
// times in order and true, for every kind, on statuses and states as the wire carries them.
#include <gtest/gtest.h>

#include <vector>

#include "fault_tracker.h"

namespace caging {
namespace {

constexpr double kDt = 0.01;

msg::StepStatus Status(std::uint64_t tick, std::vector<int32_t> missing = {}, std::vector<int32_t> late = {},
                       bool held = false, std::uint32_t coordinator = 1) {
  msg::StepStatus s;
  s.tick(tick);
  s.missing_robots(missing);
  s.late_robots(late);
  s.held(held);
  s.coordinator_id(coordinator);
  return s;
}

void ExpectOrdered(const FaultReport& r) {
  ASSERT_TRUE(r.detected_s.has_value()) << r.participant;
  ASSERT_TRUE(r.recovered_s.has_value()) << r.participant;
  EXPECT_LE(r.injected_s, *r.detected_s) << r.participant;
  EXPECT_LT(*r.detected_s, *r.recovered_s) << r.participant;
}

TEST(FaultTracker, ADeathNobodyInjectedIsRecoveredOnlyAfterTheSystemNoticedIt) {
  // robot-2 killed from outside: reaped at 27.970 s; the statuses list it missing from 27.98 to 28.27.
  FaultTracker tracker({}, kDt);
  tracker.Died("robot-2", 27.970, "robot-2 was killed by signal 9");
  tracker.ObserveStatus(Status(2797), 27.973);  // before the coordinator misses it: neither noticed nor over
  ASSERT_EQ(tracker.reports().size(), 1u);
  EXPECT_FALSE(tracker.reports()[0].detected_s);
  EXPECT_FALSE(tracker.reports()[0].recovered_s);
  for (std::uint64_t tick = 2798; tick < 2828; ++tick) tracker.ObserveStatus(Status(tick, {2}, {}, true), tick * kDt);
  tracker.ObserveStatus(Status(2828), 28.28);
  const FaultReport& r = tracker.reports()[0];
  EXPECT_EQ(r.kind, ParticipantFault::kCrash);
  ExpectOrdered(r);
  EXPECT_DOUBLE_EQ(r.injected_s, 27.970);
  EXPECT_DOUBLE_EQ(*r.detected_s, 27.98);
  EXPECT_DOUBLE_EQ(*r.recovered_s, 28.28);
}

TEST(FaultTracker, APlannedKillIsDetectedAtTheFirstStatusMissingIt) {
  FaultTracker tracker({wire::ParseFaultSpec("kill:robot-1@10", 3, false)}, kDt);
  ASSERT_EQ(tracker.Due(10.0).size(), 1u);
  tracker.Injected(0, 10.0, "robot-1");
  tracker.Died("robot-1", 10.002, "robot-1 was killed by signal 9");  // explained by the kill: no second report
  tracker.ObserveStatus(Status(1001), 10.01);
  tracker.ObserveStatus(Status(1002, {1}, {}, true), 10.02);
  tracker.ObserveStatus(Status(1040), 10.40);
  ASSERT_EQ(tracker.reports().size(), 1u);
  ExpectOrdered(tracker.reports()[0]);
  EXPECT_DOUBLE_EQ(*tracker.reports()[0].detected_s, 10.02);
}

TEST(FaultTracker, AStandbysDeathIsSeenByItsSupervisorAndOverWhenItRunsAgain) {
  FaultTracker tracker({}, kDt);
  tracker.Died("coordinator-2", 5.0, "coordinator-2 exited with code 3");
  tracker.ObserveStatus(Status(501), 5.01);  // the leader's statuses say nothing of a standby
  tracker.Restarted("coordinator-2", 5.5);
  ASSERT_EQ(tracker.reports().size(), 1u);
  ExpectOrdered(tracker.reports()[0]);
  EXPECT_DOUBLE_EQ(*tracker.reports()[0].detected_s, 5.0);
  EXPECT_DOUBLE_EQ(*tracker.reports()[0].recovered_s, 5.5);
}

TEST(FaultTracker, AFrozenRobotIsOverOnlyAfterItsWindow) {
  FaultTracker tracker({wire::ParseFaultSpec("freeze:robot-0@2+1", 3, false)}, kDt);
  tracker.Injected(0, 2.0, "robot-0");
  tracker.ObserveStatus(Status(205, {0}, {}, true), 2.05);
  tracker.ObserveStatus(Status(250), 2.5);  // not listed for a moment, inside the window: not over
  EXPECT_FALSE(tracker.reports()[0].recovered_s);
  tracker.ObserveStatus(Status(301), 3.01);
  ExpectOrdered(tracker.reports()[0]);
  EXPECT_DOUBLE_EQ(*tracker.reports()[0].recovered_s, 3.01);
}

msg::TeamMeasurement Measurement(std::uint32_t replica, std::uint32_t term, std::uint64_t tick) {
  msg::TeamMeasurement m;
  m.replica(replica);
  m.term(term);
  m.tick(tick);
  return m;
}

TEST(FaultTracker, AStandbysFreezeIsDetectedWhenTheKernelSaysItStoppedAndOverWhenItContinues) {
  FaultTracker tracker({wire::ParseFaultSpec("freeze:coordinator-2@4+0.5", 3, true)}, kDt);
  tracker.Injected(0, 4.0, tracker.Leading("coordinator-2"));
  tracker.ObserveStatus(Status(401), 4.01);  // the leader's statuses say nothing of a standby
  EXPECT_FALSE(tracker.reports()[0].detected_s);
  tracker.Stopped("coordinator-2", 4.0001);
  tracker.ObserveStatus(Status(420), 4.2);
  EXPECT_FALSE(tracker.reports()[0].recovered_s);
  tracker.Continued("coordinator-2", 4.5);
  ExpectOrdered(tracker.reports()[0]);
  EXPECT_DOUBLE_EQ(*tracker.reports()[0].detected_s, 4.0001);
  EXPECT_DOUBLE_EQ(*tracker.reports()[0].recovered_s, 4.5);
}

TEST(FaultTracker, TheEnvironmentAndTheCoordinatorAreTheOnesLeading) {
  FaultTracker tracker({}, kDt);
  EXPECT_EQ(tracker.Leading("environment"), "environment");
  EXPECT_EQ(tracker.Leading("coordinator"), "coordinator");
  tracker.ObserveMeasurement(Measurement(2, 2, 1000), 10.0);  // environment-2 took over
  tracker.ObserveStatus(Status(1001, {}, {}, false, 2), 10.01);  // and so did coordinator-2
  EXPECT_EQ(tracker.Leading("environment"), "environment-2");
  EXPECT_EQ(tracker.Leading("coordinator"), "coordinator-2");
  EXPECT_EQ(tracker.Leading("environment-2"), "environment-2");
  EXPECT_EQ(tracker.Leading("robot-1"), "robot-1");
}

TEST(FaultTracker, AStatusSentBeforeTheTakeoverThatShowedTheFaultIsNoRecovery) {
  // The leading environment killed; the standby's first measurement (sent at 10.0149) is taken in before the
  // coordinator's status of the period (sent at 10.0147): that status says nothing of the takeover.
  FaultTracker tracker({wire::ParseFaultSpec("kill:environment@10", 3, true)}, kDt);
  tracker.Injected(0, 10.0, tracker.Leading("environment"));
  tracker.ObserveMeasurement(Measurement(2, 2, 1001), 10.0149);
  EXPECT_DOUBLE_EQ(*tracker.reports()[0].detected_s, 10.0149);
  tracker.ObserveStatus(Status(1001), 10.0147);
  EXPECT_FALSE(tracker.reports()[0].recovered_s);
  tracker.ObserveStatus(Status(1002), 10.0247);
  ExpectOrdered(tracker.reports()[0]);
  EXPECT_DOUBLE_EQ(*tracker.reports()[0].recovered_s, 10.0247);
}

TEST(FaultTracker, ADelayedStandbyThatTakesOverIsDetectedAsALeaderIs) {
  FaultTracker tracker({wire::ParseFaultSpec("delay:environment-2@5+2=0.011", 3, true)}, kDt);
  tracker.Injected(0, 5.0, tracker.Leading("environment-2"));
  tracker.ObserveStatus(Status(501), 5.01);
  tracker.ObserveMeasurement(Measurement(2, 2, 520), 5.2);  // the leader died: the delayed standby leads
  EXPECT_FALSE(tracker.reports()[0].detected_s);
  tracker.ObserveStatus(Status(521, {}, {}, false), 5.21);
  EXPECT_FALSE(tracker.reports()[0].detected_s);
  msg::StepStatus missing = Status(522, {}, {}, true);
  missing.environment_missing(true);  // its measurements come late
  tracker.ObserveStatus(missing, 5.22);
  EXPECT_DOUBLE_EQ(*tracker.reports()[0].detected_s, 5.22);
  tracker.ObserveStatus(Status(700), 7.0);
  ExpectOrdered(tracker.reports()[0]);
}

}  // namespace
}  // namespace caging
