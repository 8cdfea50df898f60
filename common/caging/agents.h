// Decision agents of paper Section 7: when to leave the current phase, from the phase measure alpha (eq. 35).
#pragma once

#include <cstdint>
#include <memory>
#include <random>
#include <string>

namespace caging {

// alpha = 1 - exp(-|e_S|_2), eq. (35).
double PhaseMeasure(double phase_error_norm);

enum class AgentKind { kDtmc, kFsm };
const char* AgentName(AgentKind kind);

class DecisionAgent {
 public:
  virtual ~DecisionAgent() = default;
  virtual AgentKind kind() const = 0;
  // Called once per control period with the current phase's alpha; true means move to the next phase.
  virtual bool Advance(double alpha) = 0;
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
