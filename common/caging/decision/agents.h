// Decision agents of paper Section 7: when to leave the current phase, from the phase measure alpha (eq. 35).
#pragma once

#include <cstdint>
#include <limits>
#include <memory>
#include <random>
#include <string>

#include "caging/model/random.h"

namespace caging {

// alpha = 1 - exp(-|e_S|_2), eq. (35).
double PhaseMeasure(double phase_error_norm);

enum class AgentKind { kDtmc, kFsm, kDtmcRecovering };
// "dtmc", "fsm", "dtmc-recovering".
const char* AgentName(AgentKind kind);
// The kind named by AgentName; false if `name` names none.
bool ParseAgentName(const std::string& name, AgentKind* kind);
// Every kind's name, in order, joined by `separator`: "dtmc, fsm, dtmc-recovering".
std::string AgentNames(const char* separator = ", ");

// What an agent decides in a control period: stay in the current phase, advance to the next one, or go back to the
// previous one (only the recovering DTMC does).
enum class Decision { kStay, kAdvance, kBack };

// What an agent is told in a control period.
struct DecisionInput {
  int phase = 0;             // the current phase's index in the chain (0 = the first)
  double alpha = 0;          // its measure, eq. (35)
  double error_norm = 0;     // its |e_S|_2 (alpha = 1 - exp(-error_norm))
  // |e_S|_2 of the previous phase's tasks on the same measured state; NaN where going back is not possible (the
  // first phase) or not asked for (uses_previous_phase() false).
  double previous_error_norm = std::numeric_limits<double>::quiet_NaN();
};

class DecisionAgent {
 public:
  virtual ~DecisionAgent() = default;
  virtual AgentKind kind() const = 0;
  // Called once per control period with the current phase's alpha; true means move to the next phase.
  virtual bool Advance(double alpha) = 0;
  // Whether Decide needs previous_error_norm (evaluating it costs the previous phase's tasks).
  virtual bool uses_previous_phase() const { return false; }
  // The period's decision. The published agents only move forward: Decide is Advance, drawing the same numbers.
  virtual Decision Decide(const DecisionInput& in) { return Advance(in.alpha) ? Decision::kAdvance : Decision::kStay; }
};

// The row of the transition matrix from the current phase, eq. (36): the nominal probabilities p_s (stay) and
// p_a = 1 - p_s (advance) weighted by alpha and 1 - alpha and renormalised:
//   P(stay) = p_s alpha / mu,  P(advance) = p_a (1 - alpha) / mu,  mu = p_s alpha + p_a (1 - alpha).
struct TransitionRow {
  double stay;
  double advance;
};
TransitionRow DtmcTransition(double alpha, double p_stay);

// Samples the chain with its own seeded generator: the same seed and the same alphas give the same decisions.
class DtmcAgent final : public DecisionAgent {
 public:
  DtmcAgent(double p_stay, std::uint64_t seed);
  AgentKind kind() const override { return AgentKind::kDtmc; }
  bool Advance(double alpha) override;

 private:
  double p_stay_;
  std::mt19937_64 rng_;  // Its output sequence is fixed by the C++ standard.
};

// The DTMC that can undo a premature transition (docs/mathematics.md, section 8.1). From phase k it may go back to
// phase k - 1 when that phase's error, evaluated on the current state, has grown again beyond the error it had
// when it was left:
//   g    = max(0, |e_{k-1}| - |e_{k-1}|_exit - margin),   beta = 1 - exp(-g)      (how far k - 1 came undone)
//   back = p_a beta / (p_s (1 - beta) + p_a beta)                                 (the published rule, mirrored)
//   stay = (1 - back) P_stay(alpha_k),  advance = (1 - back) P_advance(alpha_k)    (eq. 36 as in DtmcTransition)
// back is 0 while g = 0, so a phase whose predecessor holds behaves exactly like the published chain's.
struct RecoveringRow {
  double back;
  double stay;
  double advance;
};
RecoveringRow RecoveringTransition(double alpha, double previous_growth, double p_stay);
// beta's argument g from the previous phase's error now, when it was left, and the margin.
double RegressionGrowth(double previous_error_norm, double exit_error_norm, double margin);

class RecoveringDtmcAgent final : public DecisionAgent {
 public:
  // margin: how much the previous phase's error may grow beyond its exit value before going back is possible
  // (units of |e_S|); the default is justified in docs/mathematics.md, section 8.1.
  static constexpr double kDefaultMargin = 0.5;
  RecoveringDtmcAgent(double p_stay, std::uint64_t seed, double margin = kDefaultMargin);
  AgentKind kind() const override { return AgentKind::kDtmcRecovering; }
  // Forward only (previous phase unknown): the published chain.
  bool Advance(double alpha) override;
  bool uses_previous_phase() const override { return true; }
  // One uniform number per period samples the three-way row. Records the error each phase is left with.
  Decision Decide(const DecisionInput& in) override;
  double margin() const { return margin_; }

 private:
  static constexpr int kMaxPhases = 8;
  double Uniform();
  double p_stay_;
  double margin_;
  std::mt19937_64 rng_;
  double exit_error_[kMaxPhases] = {};  // |e_S| of each phase when it was last left forward
};

// The finite-state machine the paper compares against: advance as soon as alpha drops below the flag.
class FsmAgent final : public DecisionAgent {
 public:
  explicit FsmAgent(double alpha_threshold) : alpha_threshold_(alpha_threshold) {}
  AgentKind kind() const override { return AgentKind::kFsm; }
  bool Advance(double alpha) override { return alpha < alpha_threshold_; }

 private:
  double alpha_threshold_;
};

std::unique_ptr<DecisionAgent> MakeAgent(AgentKind kind, double p_stay, double fsm_threshold, std::uint64_t seed);

}  // namespace caging
