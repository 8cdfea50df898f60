#include "caging/agents.h"

#include <cmath>
#include <stdexcept>

namespace caging {

double PhaseMeasure(double phase_error_norm) { return 1.0 - std::exp(-phase_error_norm); }

const char* AgentName(AgentKind kind) { return kind == AgentKind::kDtmc ? "dtmc" : "fsm"; }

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
  // A uniform double in [0, 1) from the top 53 bits: unlike std::uniform_real_distribution, the same on every
  // standard library.
  const double u = static_cast<double>(rng_() >> 11) * 0x1.0p-53;
  return u < DtmcTransition(alpha, p_stay_).advance;
}

std::unique_ptr<DecisionAgent> MakeAgent(AgentKind kind, double p_stay, double fsm_threshold, std::uint64_t seed) {
  if (kind == AgentKind::kDtmc) return std::make_unique<DtmcAgent>(p_stay, seed);
  return std::make_unique<FsmAgent>(fsm_threshold);
}

}  // namespace caging
