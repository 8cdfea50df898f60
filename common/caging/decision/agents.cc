#include "caging/decision/agents.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace caging {

double PhaseMeasure(double phase_error_norm) { return 1.0 - std::exp(-phase_error_norm); }

namespace {
constexpr AgentKind kAgentKinds[] = {AgentKind::kDtmc, AgentKind::kFsm, AgentKind::kDtmcRecovering};
}  // namespace

const char* AgentName(AgentKind kind) {
  switch (kind) {
    case AgentKind::kDtmc: return "dtmc";
    case AgentKind::kFsm: return "fsm";
    case AgentKind::kDtmcRecovering: return "dtmc-recovering";
  }
  return "?";
}

bool ParseAgentName(const std::string& name, AgentKind* kind) {
  for (AgentKind k : kAgentKinds) {
    if (name == AgentName(k)) {
      *kind = k;
      return true;
    }
  }
  return false;
}

std::string AgentNames(const char* separator) {
  std::string names;
  for (AgentKind k : kAgentKinds) names += (names.empty() ? "" : separator) + std::string(AgentName(k));
  return names;
}

TransitionRow DtmcTransition(double alpha, double p_stay) {
  const double p_advance = 1.0 - p_stay;
  const double stay = p_stay * alpha;
  const double advance = p_advance * (1.0 - alpha);
  const double mu = stay + advance;  // > 0 for alpha in [0, 1] and 0 < p_stay < 1
  return {stay / mu, advance / mu};
}

DtmcAgent::DtmcAgent(double p_stay, std::uint64_t seed) : p_stay_(p_stay), rng_(seed) {
  if (!(p_stay > 0 && p_stay < 1)) throw std::invalid_argument("DtmcAgent: p_stay must lie in (0, 1)");
}

bool DtmcAgent::Advance(double alpha) {
  return Uniform01(rng_) < DtmcTransition(alpha, p_stay_).advance;
}

double RegressionGrowth(double previous_error_norm, double exit_error_norm, double margin) {
  if (!(previous_error_norm >= 0)) return 0;  // NaN: no previous phase to go back to
  return std::max(0.0, previous_error_norm - exit_error_norm - margin);
}

RecoveringRow RecoveringTransition(double alpha, double previous_growth, double p_stay) {
  const double beta = 1.0 - std::exp(-previous_growth);
  const double p_back = 1.0 - p_stay;  // the published p_a, the nominal chance of a transition
  const double back_weight = p_back * beta;
  const double back = back_weight / (p_stay * (1.0 - beta) + back_weight);  // denominator > 0 for p_stay in (0, 1)
  const TransitionRow forward = DtmcTransition(alpha, p_stay);
  return {back, (1.0 - back) * forward.stay, (1.0 - back) * forward.advance};
}

RecoveringDtmcAgent::RecoveringDtmcAgent(double p_stay, std::uint64_t seed, double margin)
    : p_stay_(p_stay), margin_(margin), rng_(seed) {
  if (!(p_stay > 0 && p_stay < 1)) throw std::invalid_argument("RecoveringDtmcAgent: p_stay must lie in (0, 1)");
  if (!(margin >= 0) || !std::isfinite(margin)) {
    throw std::invalid_argument("RecoveringDtmcAgent: margin must be finite and >= 0");
  }
}

double RecoveringDtmcAgent::Uniform() { return Uniform01(rng_); }

bool RecoveringDtmcAgent::Advance(double alpha) { return Uniform() < DtmcTransition(alpha, p_stay_).advance; }

Decision RecoveringDtmcAgent::Decide(const DecisionInput& in) {
  if (in.phase < 0 || in.phase >= kMaxPhases) throw std::invalid_argument("RecoveringDtmcAgent: phase out of range");
  const double exit_error = in.phase > 0 ? exit_error_[in.phase - 1] : 0.0;
  const double growth = in.phase > 0 ? RegressionGrowth(in.previous_error_norm, exit_error, margin_) : 0.0;
  const RecoveringRow row = RecoveringTransition(in.alpha, growth, p_stay_);
  const double u = Uniform();
  if (u < row.back) return Decision::kBack;
  if (u < row.back + row.advance) {
    exit_error_[in.phase] = in.error_norm;
    return Decision::kAdvance;
  }
  return Decision::kStay;
}

std::unique_ptr<DecisionAgent> MakeAgent(AgentKind kind, double p_stay, double fsm_threshold, std::uint64_t seed) {
  if (kind == AgentKind::kDtmc) return std::make_unique<DtmcAgent>(p_stay, seed);
  if (kind == AgentKind::kDtmcRecovering) return std::make_unique<RecoveringDtmcAgent>(p_stay, seed);
  return std::make_unique<FsmAgent>(fsm_threshold);
}

}  // namespace caging
