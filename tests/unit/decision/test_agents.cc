// Unit tests of the decision agents (agents.h) against paper-math.md section 5.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>
#include <stdexcept>
#include <vector>

#include "caging/decision/agents.h"

namespace caging {
namespace {

constexpr double kPStay = 1499.0 / 1500.0;

// eq. (36) as read in the note, computed here: P(advance) = p_a (1 - alpha) / (p_s alpha + p_a (1 - alpha)).
double AdvanceProbability(double alpha, double p_stay) {
  const double p_a = 1.0 - p_stay;
  return p_a * (1 - alpha) / (p_stay * alpha + p_a * (1 - alpha));
}

// x rounded to two significant digits, as an integer mantissa (4.5e-6 -> 45).
long TwoDigits(double x) {
  const double exponent = std::floor(std::log10(x)) - 1;
  return std::lround(x / std::pow(10.0, exponent));
}

std::vector<bool> Decisions(DecisionAgent* agent, double alpha, int count) {
  std::vector<bool> out;
  for (int k = 0; k < count; ++k) out.push_back(agent->Advance(alpha));
  return out;
}

TEST(Agents, TransitionRowsSumToOne) {
  for (double p_stay : {1e-3, 0.1, 0.5, 0.9, kPStay, 0.999999}) {
    for (int k = 0; k <= 100; ++k) {
      const double alpha = k / 100.0;
      const TransitionRow row = DtmcTransition(alpha, p_stay);
      EXPECT_NEAR(row.stay + row.advance, 1.0, 1e-15) << alpha << " " << p_stay;
      EXPECT_GE(row.stay, 0.0);
      EXPECT_GE(row.advance, 0.0);
      EXPECT_LE(row.advance, 1.0);
      EXPECT_NEAR(row.advance, AdvanceProbability(alpha, p_stay), 1e-15);
    }
  }
}

TEST(Agents, HandComputedAdvanceProbabilities) {
  struct Case {
    double error_norm;
    long rounded;  // two significant digits, from the note
  };
  // ~4.5e-6 at 5, ~3.9e-4 at 1, ~0.062 at 0.01, ~0.40 at 0.001.
  for (const Case c : {Case{5.0, 45}, Case{1.0, 39}, Case{0.01, 62}, Case{0.001, 40}}) {
    const double alpha = PhaseMeasure(c.error_norm);
    EXPECT_NEAR(alpha, 1 - std::exp(-c.error_norm), 1e-15);
    const double p = DtmcTransition(alpha, kPStay).advance;
    const double expected = AdvanceProbability(1 - std::exp(-c.error_norm), kPStay);
    EXPECT_NEAR(p, expected, 1e-12 * expected) << c.error_norm;
    EXPECT_EQ(TwoDigits(p), c.rounded) << c.error_norm << ": " << p;
  }
  // The orders of magnitude as well (two digits alone do not fix them).
  EXPECT_NEAR(DtmcTransition(PhaseMeasure(5.0), kPStay).advance, 4.5e-6, 0.05e-6);
  EXPECT_NEAR(DtmcTransition(PhaseMeasure(1.0), kPStay).advance, 3.9e-4, 0.05e-4);
  EXPECT_NEAR(DtmcTransition(PhaseMeasure(0.01), kPStay).advance, 0.062, 0.0005);
  EXPECT_NEAR(DtmcTransition(PhaseMeasure(0.001), kPStay).advance, 0.40, 0.005);
  // At e = 0 the agent advances for sure, and at alpha = 1 it never does.
  EXPECT_EQ(DtmcTransition(PhaseMeasure(0.0), kPStay).advance, 1.0);
  EXPECT_EQ(DtmcTransition(1.0, kPStay).advance, 0.0);
}

TEST(Agents, PhaseMeasureIsZeroAtZeroAndMonotone) {
  EXPECT_EQ(PhaseMeasure(0.0), 0.0);
  double previous = PhaseMeasure(0.0);
  for (double e = 1e-4; e < 50; e *= 1.3) {
    const double alpha = PhaseMeasure(e);
    // Strictly increasing while 1 - exp(-e) is representable below 1; beyond e ~ 37 it rounds to 1.
    if (e < 30) {
      EXPECT_GT(alpha, previous) << e;
    } else {
      EXPECT_GE(alpha, previous) << e;
    }
    EXPECT_LT(alpha, 1.0 + 1e-15);
    EXPECT_NEAR(alpha, 1 - std::exp(-e), 1e-15);
    previous = alpha;
  }
  EXPECT_NEAR(PhaseMeasure(40.0), 1.0, 1e-15);
}

TEST(Agents, DtmcIsReproducibleBySeed) {
  const double alpha = PhaseMeasure(0.001);  // P(advance) ~ 0.4: a rich sequence
  DtmcAgent a(kPStay, 42), b(kPStay, 42), c(kPStay, 43);
  const std::vector<bool> da = Decisions(&a, alpha, 5000);
  const std::vector<bool> db = Decisions(&b, alpha, 5000);
  const std::vector<bool> dc = Decisions(&c, alpha, 5000);
  EXPECT_EQ(da, db);
  EXPECT_NE(da, dc);
  // Through the factory too.
  auto f1 = MakeAgent(AgentKind::kDtmc, kPStay, 0.001, 42);
  EXPECT_EQ(f1->kind(), AgentKind::kDtmc);
  EXPECT_EQ(Decisions(f1.get(), alpha, 5000), da);
}

TEST(Agents, DtmcEmpiricalFrequencyMatchesFormula) {
  for (double error_norm : {0.001, 0.01}) {
    const double alpha = PhaseMeasure(error_norm);
    const double p = AdvanceProbability(alpha, kPStay);
    DtmcAgent agent(kPStay, 7);
    const int draws = 200000;
    int advances = 0;
    for (int k = 0; k < draws; ++k) advances += agent.Advance(alpha) ? 1 : 0;
    const double frequency = static_cast<double>(advances) / draws;
    const double sigma = std::sqrt(p * (1 - p) / draws);
    EXPECT_NEAR(frequency, p, 4 * sigma) << error_norm;
  }
  // alpha = 1: never advances; alpha = 0: always.
  DtmcAgent agent(kPStay, 8);
  for (int k = 0; k < 1000; ++k) EXPECT_FALSE(agent.Advance(1.0));
  for (int k = 0; k < 1000; ++k) EXPECT_TRUE(agent.Advance(0.0));
}

TEST(Agents, FsmAdvancesBelowThreshold) {
  FsmAgent fsm(0.001);
  EXPECT_EQ(fsm.kind(), AgentKind::kFsm);
  EXPECT_TRUE(fsm.Advance(0.000999));
  EXPECT_TRUE(fsm.Advance(std::nextafter(0.001, 0.0)));
  EXPECT_FALSE(fsm.Advance(0.001));
  EXPECT_FALSE(fsm.Advance(0.001001));
  EXPECT_TRUE(fsm.Advance(0.0));
  EXPECT_FALSE(fsm.Advance(0.5));
  // Deterministic: the same alpha, the same answer, every time.
  for (int k = 0; k < 100; ++k) EXPECT_FALSE(fsm.Advance(0.0011));
  auto made = MakeAgent(AgentKind::kFsm, kPStay, 0.001, 1);
  EXPECT_EQ(made->kind(), AgentKind::kFsm);
  EXPECT_TRUE(made->Advance(0.0009));
  EXPECT_FALSE(made->Advance(0.0011));
}

TEST(Agents, DtmcRejectsPStayOutsideOpenUnitInterval) {
  for (double bad : {0.0, 1.0, -0.1, 1.1, std::numeric_limits<double>::quiet_NaN()}) {
    EXPECT_THROW(DtmcAgent(bad, 1), std::invalid_argument) << bad;
  }
  EXPECT_NO_THROW(DtmcAgent(kPStay, 1));
}

TEST(Agents, Names) {
  EXPECT_STREQ(AgentName(AgentKind::kDtmc), "dtmc");
  EXPECT_STREQ(AgentName(AgentKind::kFsm), "fsm");
  EXPECT_STREQ(AgentName(AgentKind::kDtmcRecovering), "dtmc-recovering");
  for (AgentKind k : {AgentKind::kDtmc, AgentKind::kFsm, AgentKind::kDtmcRecovering}) {
    AgentKind parsed = AgentKind::kFsm;
    EXPECT_TRUE(ParseAgentName(AgentName(k), &parsed));
    EXPECT_EQ(parsed, k);
  }
  AgentKind untouched = AgentKind::kFsm;
  EXPECT_FALSE(ParseAgentName("DTMC", &untouched));
  EXPECT_EQ(untouched, AgentKind::kFsm);
}

// The recovering DTMC (docs/mathematics.md, 8.1).
TEST(RecoveringAgent, RowsSumToOneAndReduceToThePublishedRowWithoutGrowth) {
  for (double p_stay : {0.1, 0.5, kPStay}) {
    for (int a = 0; a <= 20; ++a) {
      for (double growth : {0.0, 1e-6, 0.01, 0.5, 1.0, 5.0, 50.0}) {
        const double alpha = a / 20.0;
        const RecoveringRow row = RecoveringTransition(alpha, growth, p_stay);
        EXPECT_NEAR(row.back + row.stay + row.advance, 1.0, 1e-15);
        EXPECT_GE(row.back, 0.0);
        EXPECT_GE(row.stay, 0.0);
        EXPECT_GE(row.advance, 0.0);
        if (growth == 0.0) {
          const TransitionRow published = DtmcTransition(alpha, p_stay);
          EXPECT_EQ(row.back, 0.0);
          EXPECT_EQ(row.stay, published.stay);
          EXPECT_EQ(row.advance, published.advance);
        }
      }
    }
  }
}

TEST(RecoveringAgent, HandComputedBackProbabilities) {
  // beta = 1 - e^-g, back = p_a beta / (p_s (1 - beta) + p_a beta), p_a = 1/1500.
  const double p_a = 1.0 / 1500;
  // g = ln 2: beta = 1/2, back = p_a exactly (the published chain's nominal rate).
  EXPECT_NEAR(RecoveringTransition(0.3, std::log(2.0), kPStay).back, p_a, 1e-15);
  // g = 1: beta = 0.63212, back = p_a 0.63212 / (p_s 0.36788 + p_a 0.63212) = 4.2141e-4 / 0.36806 = 1.14497e-3.
  EXPECT_NEAR(RecoveringTransition(0.3, 1.0, kPStay).back, 1.14497e-3, 1e-8);
  // g = 3: beta = 0.950213, back = 6.3348e-4 / 0.050388 = 1.25721e-2.
  EXPECT_NEAR(RecoveringTransition(0.3, 3.0, kPStay).back, 1.25721e-2, 1e-7);
  // Growth: the previous error beyond its exit value and the margin, never negative; NaN (no previous) is 0.
  EXPECT_DOUBLE_EQ(RegressionGrowth(2.0, 0.03, 0.5), 1.47);
  EXPECT_EQ(RegressionGrowth(0.4, 0.03, 0.5), 0.0);
  EXPECT_EQ(RegressionGrowth(std::numeric_limits<double>::quiet_NaN(), 0.0, 0.5), 0.0);
}

TEST(RecoveringAgent, DecidesLikeThePublishedChainWhileThePreviousPhaseHolds) {
  DtmcAgent published(kPStay, 99);
  RecoveringDtmcAgent recovering(kPStay, 99);
  EXPECT_EQ(recovering.kind(), AgentKind::kDtmcRecovering);
  EXPECT_TRUE(recovering.uses_previous_phase());
  for (int k = 0; k < 20000; ++k) {
    DecisionInput in;
    in.phase = 1 + k % 2;
    in.error_norm = 0.001 * (k % 50);
    in.alpha = PhaseMeasure(in.error_norm);
    in.previous_error_norm = 0.2;  // below exit (0) + margin (0.5): no growth
    const Decision d = recovering.Decide(in);
    EXPECT_NE(d, Decision::kBack);
    EXPECT_EQ(d == Decision::kAdvance, published.Advance(in.alpha)) << k;
  }
}

TEST(RecoveringAgent, GoesBackWhenThePreviousPhaseComesUndoneAndNotOtherwise) {
  RecoveringDtmcAgent agent(kPStay, 5);
  // Leave phase 0 with error 0.01 (alpha 0 forces the advance).
  DecisionInput leave;
  leave.phase = 0;
  leave.alpha = 0.0;
  leave.error_norm = 0.01;
  ASSERT_EQ(agent.Decide(leave), Decision::kAdvance);
  // In phase 1 with a large own error (never advances): the previous phase's error within exit + margin never
  // sends it back; far beyond, it goes back within a few periods.
  DecisionInput in;
  in.phase = 1;
  in.alpha = 1.0;
  in.error_norm = 50;
  for (int k = 0; k < 5000; ++k) {
    in.previous_error_norm = 0.01 + 0.5 * (k % 100) / 100.0;  // up to exit + margin
    ASSERT_EQ(agent.Decide(in), Decision::kStay) << k;
  }
  in.previous_error_norm = 20;  // growth ~19.5: beta ~ 1, back ~ 1
  int backs = 0;
  for (int k = 0; k < 100; ++k) backs += agent.Decide(in) == Decision::kBack;
  EXPECT_GE(backs, 99);
  // The first phase has no previous one: never back, whatever is passed.
  DecisionInput first;
  first.phase = 0;
  first.alpha = 1.0;
  first.error_norm = 50;
  first.previous_error_norm = 100;
  for (int k = 0; k < 1000; ++k) EXPECT_EQ(agent.Decide(first), Decision::kStay);
  EXPECT_THROW(RecoveringDtmcAgent(kPStay, 1, -1.0), std::invalid_argument);
  EXPECT_THROW(RecoveringDtmcAgent(1.0, 1), std::invalid_argument);
}

TEST(RecoveringAgent, BackFrequencyMatchesTheRow) {
  RecoveringDtmcAgent agent(kPStay, 17);
  DecisionInput leave;
  leave.alpha = 0.0;
  leave.error_norm = 0.0;
  ASSERT_EQ(agent.Decide(leave), Decision::kAdvance);
  DecisionInput in;
  in.phase = 1;
  in.alpha = 1.0;  // no advance
  in.error_norm = 50;
  in.previous_error_norm = 0.5 + 3.0;  // growth 3: back = 1.25721e-2
  const int draws = 200000;
  int backs = 0;
  for (int k = 0; k < draws; ++k) backs += agent.Decide(in) == Decision::kBack;
  const double p = RecoveringTransition(1.0, 3.0, kPStay).back;
  EXPECT_NEAR(static_cast<double>(backs) / draws, p, 4 * std::sqrt(p * (1 - p) / draws));
}

}  // namespace
}  // namespace caging
