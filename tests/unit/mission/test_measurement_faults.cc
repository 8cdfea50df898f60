// Unit tests of the measurement faults (measurement_faults.h): each model's effect, no effect outside its window,
// determinism, and the spec parser's errors.
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "caging/mission/measurement_faults.h"

namespace caging {
namespace {

constexpr double kDt = 0.01;

// A team moving at constant speed: robot i at x = i + t, y = -t, theta = 0.1 t, velocity (1, -1, 0.1).
TeamState Truth(int robots, double t) {
  TeamState team(robots);
  for (int i = 0; i < robots; ++i) {
    team.q.segment<3>(3 * i) << i + t, -t, 0.1 * t;
    team.qdot.segment<3>(3 * i) << 1, -1, 0.1;
  }
  return team;
}

MeasurementFault Fault(FaultKind kind, int robot, double t0, double t1, double p = 1) {
  MeasurementFault f;
  f.kind = kind;
  f.robot = robot;
  f.t0_s = t0;
  f.t1_s = t1;
  f.probability = p;
  return f;
}

// The measurements of steps 0..steps-1.
std::vector<TeamState> Measure(MeasurementChannel& channel, int robots, int steps) {
  std::vector<TeamState> seen;
  for (int k = 0; k < steps; ++k) {
    const TeamState truth = Truth(robots, k * kDt);
    seen.push_back(channel.Observe(k, k * kDt, truth));
  }
  return seen;
}

TEST(MeasurementFaults, NoFaultReturnsTheTruthItself) {
  MeasurementChannel channel;
  const TeamState truth = Truth(3, 1.0);
  EXPECT_EQ(&channel.Observe(0, 0.0, truth), &truth);
  EXPECT_FALSE(channel.has_faults());
}

TEST(MeasurementFaults, DropHoldsTheLastReceivedSample) {
  MeasurementChannel channel(3, {Fault(FaultKind::kDrop, 1, 0.1, 0.2, 0.5)}, 7);
  const std::vector<TeamState> seen = Measure(channel, 3, 40);
  int dropped = 0;
  for (int k = 0; k < 40; ++k) {
    const double t = k * kDt;
    const TeamState truth = Truth(3, t);
    // The other robots are never touched.
    EXPECT_EQ(seen[k].q.segment<3>(0), truth.q.segment<3>(0));
    EXPECT_EQ(seen[k].q.segment<3>(6), truth.q.segment<3>(6));
    if (k < 10 || k >= 20) {
      EXPECT_EQ(seen[k].q, truth.q) << k;  // outside [t0, t1)
      continue;
    }
    if (seen[k].q.segment<3>(3) != truth.q.segment<3>(3)) {
      ++dropped;
      // Held: equal to what was seen in the period before.
      EXPECT_EQ(seen[k].q.segment<3>(3), seen[k - 1].q.segment<3>(3)) << k;
      EXPECT_EQ(seen[k].qdot.segment<3>(3), seen[k - 1].qdot.segment<3>(3)) << k;
    }
  }
  EXPECT_GT(dropped, 0);
  EXPECT_LT(dropped, 10);
}

TEST(MeasurementFaults, DropRateMatchesItsProbability) {
  MeasurementChannel channel(1, {Fault(FaultKind::kDrop, -1, 0.0, 1000.0, 0.3)}, 11);
  int dropped = 0;
  const int n = 20000;
  for (int k = 0; k < n; ++k) {
    const TeamState truth = Truth(1, k * kDt);
    channel.Observe(k, k * kDt, truth);
    dropped += channel.faulted(0);
  }
  // Binomial(20000, 0.3): sd 65; 5 sd.
  EXPECT_NEAR(dropped, 0.3 * n, 5 * std::sqrt(n * 0.3 * 0.7));
}

TEST(MeasurementFaults, FreezeHoldsTheValueAtT0) {
  MeasurementChannel channel(2, {Fault(FaultKind::kStale, 0, 0.05, 0.15)}, 1);
  const std::vector<TeamState> seen = Measure(channel, 2, 30);
  const TeamState at_t0 = Truth(2, 5 * kDt);
  for (int k = 0; k < 30; ++k) {
    const TeamState truth = Truth(2, k * kDt);
    if (k >= 5 && k < 15) {
      EXPECT_EQ(seen[k].q.segment<3>(0), at_t0.q.segment<3>(0)) << k;
      EXPECT_EQ(seen[k].qdot.segment<3>(0), at_t0.qdot.segment<3>(0)) << k;
      EXPECT_EQ(seen[k].q.segment<3>(3), truth.q.segment<3>(3)) << k;
    } else {
      EXPECT_EQ(seen[k].q, truth.q) << k;
    }
  }
}

TEST(StuckMeasurementCheck, FlagsAFrozenMovingRobotFromItsSecondFrozenPeriod) {
  MeasurementChannel channel(2, {Fault(FaultKind::kStale, 0, 0.05, 0.15)}, 1);
  const std::vector<TeamState> seen = Measure(channel, 2, 30);
  StuckMeasurementCheck check(2);
  for (int k = 0; k < 30; ++k) {
    check.Observe(seen[k], kDt);
    // Period 5 is the stale window's first: its value is still that period's own.
    EXPECT_EQ(check.stuck(0), k >= 6 && k < 15) << k;
    EXPECT_FALSE(check.stuck(1)) << k;
  }
  // A held period in between: nothing is stuck, and the next measurement has nothing to be compared with.
  check.Observe(seen[10], kDt);
  check.Observe(seen[10], kDt);
  ASSERT_TRUE(check.stuck(0));
  check.Forget();
  EXPECT_FALSE(check.stuck(0));
  check.Observe(seen[10], kDt);
  EXPECT_FALSE(check.stuck(0));
}

TEST(StuckMeasurementCheck, ARobotAtRestOrWithFreshOrSpuriousSamplesIsNotFlagged) {
  StuckMeasurementCheck check(1);
  TeamState at_rest(1);
  at_rest.q << 1.0, 2.0, 0.3;
  for (int k = 0; k < 5; ++k) {
    check.Observe(at_rest, kDt);
    EXPECT_FALSE(check.stuck(0)) << "at rest, period " << k;
  }
  at_rest.qdot << 1e-12, 0, 0;  // a creep far below a nanometre per period
  check.Observe(at_rest, kDt);
  EXPECT_FALSE(check.stuck(0));
  MeasurementFault spurious = Fault(FaultKind::kSpurious, 0, 0, 1, 0.5);
  spurious.sigma_xy_m = 0.01;
  MeasurementChannel channel(1, {spurious}, 3);
  StuckMeasurementCheck fresh(1);
  for (const TeamState& seen : Measure(channel, 1, 50)) {
    fresh.Observe(seen, kDt);
    EXPECT_FALSE(fresh.stuck(0));
  }
}

TEST(MeasurementFaults, SpuriousOffsetsThePoseWithTheGivenSpread) {
  MeasurementFault f = Fault(FaultKind::kSpurious, -1, 0.0, 1000.0, 0.5);
  f.sigma_xy_m = 0.2;
  f.sigma_theta_rad = 0.05;
  MeasurementChannel channel(2, {f}, 3);
  double sum_sq_x = 0, sum_sq_theta = 0;
  long offset = 0, samples = 0;
  for (int k = 0; k < 20000; ++k) {
    const TeamState truth = Truth(2, k * kDt);
    const TeamState& seen = channel.Observe(k, k * kDt, truth);
    EXPECT_EQ(seen.qdot, truth.qdot);  // the velocity is true
    for (int i = 0; i < 2; ++i, ++samples) {
      const Eigen::Vector3d d = seen.q.segment<3>(3 * i) - truth.q.segment<3>(3 * i);
      if (d.isZero(0)) continue;
      ++offset;
      sum_sq_x += d.x() * d.x();
      sum_sq_theta += d.z() * d.z();
    }
  }
  EXPECT_NEAR(static_cast<double>(offset) / samples, 0.5, 0.02);
  EXPECT_NEAR(std::sqrt(sum_sq_x / offset), 0.2, 0.01);
  EXPECT_NEAR(std::sqrt(sum_sq_theta / offset), 0.05, 0.0025);
}

TEST(MeasurementFaults, SameSeedSameMeasurementsOtherSeedOthers) {
  MeasurementFault f = Fault(FaultKind::kSpurious, -1, 0.0, 10.0, 0.5);
  f.sigma_xy_m = 0.1;
  const std::vector<MeasurementFault> faults = {f, Fault(FaultKind::kDrop, 2, 0.0, 10.0, 0.5)};
  MeasurementChannel a(3, faults, 42), b(3, faults, 42), c(3, faults, 43);
  const auto sa = Measure(a, 3, 200), sb = Measure(b, 3, 200), sc = Measure(c, 3, 200);
  bool differs = false;
  for (int k = 0; k < 200; ++k) {
    EXPECT_EQ(sa[k].q, sb[k].q);
    differs = differs || sa[k].q != sc[k].q;
  }
  EXPECT_TRUE(differs);
}

TEST(MeasurementFaults, RepeatedStepReturnsTheSameMeasurementWithoutDrawing) {
  MeasurementFault f = Fault(FaultKind::kSpurious, -1, 0.0, 10.0, 1.0);
  f.sigma_xy_m = 0.1;
  MeasurementChannel a(1, {f}, 5), b(1, {f}, 5);
  for (int k = 0; k < 50; ++k) {
    const TeamState truth = Truth(1, k * kDt);
    const Eigen::VectorXd first = a.Observe(k, k * kDt, truth).q;
    EXPECT_EQ(a.Observe(k, k * kDt, truth).q, first);
    EXPECT_EQ(b.Observe(k, k * kDt, truth).q, first);  // b asked once per step: the same sequence
  }
  EXPECT_THROW(a.Observe(3, 0.03, Truth(1, 0.03)), std::logic_error);
}

TEST(MeasurementFaults, SpecsRoundTripAndBadSpecsNameTheProblem) {
  const MeasurementFault f = ParseMeasurementFault("spurious:robot-2@5+5=0.25,sigma_xy=0.05,sigma_theta=0.01");
  EXPECT_EQ(f.kind, FaultKind::kSpurious);
  EXPECT_EQ(f.robot, 2);
  EXPECT_EQ(f.t0_s, 5);
  EXPECT_EQ(f.t1_s, 10);
  EXPECT_EQ(f.probability, 0.25);
  EXPECT_EQ(f.sigma_xy_m, 0.05);
  EXPECT_EQ(f.sigma_theta_rad, 0.01);
  EXPECT_EQ(FaultSpecString(f), "spurious:robot-2@5+5=0.25,sigma_xy=0.05,sigma_theta=0.01");
  EXPECT_EQ(FaultSpecString(ParseMeasurementFault(FaultSpecString(f))), FaultSpecString(f));
  const MeasurementFault stale = ParseMeasurementFault("stale:robots@1+0.5");
  EXPECT_EQ(stale.kind, FaultKind::kStale);
  EXPECT_EQ(stale.robot, -1);
  EXPECT_EQ(stale.t1_s, 1.5);
  EXPECT_EQ(FaultSpecString(stale), "stale:robots@1+0.5");
  for (const char* bad : {"jam:robot-0@1+1", "drop:robot-0@1+1", "drop:robot-0@1+1=1.5", "drop:robot-0@1=0.5",
                          "drop:robot-0@1+1=0.5,sigma_xy=1", "stale:robot-0@1+1=0.5", "drop:robot-0@x+1=0.5",
                          "drop:robot--1@1+1=0.5", "spurious:robots@1+1=0.5,sigma_xy=-1,sigma_theta=0",
                          "spurious:robots@1+1=0.5,sigma_xy=1", "drop:robot-0@1+nan=0.5", "drop:robot-01@1+1=0.5",
                          "drop:environment@1+1=0.5", "drop:robot-0+1=0.5", "kill:robot-0@1", "drop"}) {
    try {
      ParseMeasurementFault(bad);
      ADD_FAILURE() << "accepted " << bad;
    } catch (const FaultSpecError& e) {
      EXPECT_NE(std::string(e.what()).find(bad), std::string::npos) << e.what();
    }
  }
  // A robot the team does not have.
  EXPECT_THROW(MeasurementChannel(3, {ParseMeasurementFault("stale:robot-3@1+1")}, 1), FaultSpecError);
}

TEST(FaultGrammar, EveryKindWithTheValuesItTakes) {
  const FaultSpec kill = ParseFaultSpec("kill:robot-1@30");
  EXPECT_EQ(kill.kind, ParticipantFault::kKill);
  EXPECT_EQ(kill.target, "robot-1");
  EXPECT_EQ(kill.at_s, 30.0);
  const FaultSpec delay = ParseFaultSpec("delay:environment@20+5=0.03");
  EXPECT_EQ(delay.kind, ParticipantFault::kDelay);
  EXPECT_EQ(delay.duration_s, 5.0);
  EXPECT_EQ(delay.value, 0.03);
  EXPECT_FALSE(ParseFaultSpec("freeze:coordinator-2+2").at_s) << "@T is the tool's to require";
  for (const char* bad : {"kill:robot-1@30+1", "freeze:robot-1@30", "delay:robot-1@1+1", "spin:robot-1@1+1=2",
                          "crash:robot-1@1", "kill:@1", "kill:robot-1@-1", "delay:robot-1@1+1=0.1,sigma_xy=1",
                          "kill"}) {
    EXPECT_THROW(ParseFaultSpec(bad), FaultSpecError) << bad;
  }
  EXPECT_EQ(FaultNumber(0.1), "0.1");
  EXPECT_EQ(FaultNumber(10), "10");
  EXPECT_EQ(FaultNumber(2.5e-7), "2.5e-07");
  EXPECT_EQ(FaultNumber(1.0 / 3.0), "0.3333333333333333");
}

}  // namespace
}  // namespace caging
