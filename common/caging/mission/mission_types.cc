#include "caging/mission/mission_types.h"

#include <cmath>
#include <utility>

namespace caging {

namespace {

constexpr std::pair<ParticipantFault, const char*> kParticipantFaultNames[] = {
    {ParticipantFault::kKill, "kill"}, {ParticipantFault::kFreeze, "freeze"}, {ParticipantFault::kDelay, "delay"},
    {ParticipantFault::kDrop, "drop"}, {ParticipantFault::kStale, "stale"},   {ParticipantFault::kSpin, "spin"},
    {ParticipantFault::kCrash, "crash"}};

}  // namespace

const char* ParticipantFaultName(ParticipantFault kind) {
  for (const auto& [k, name] : kParticipantFaultNames) {
    if (k == kind) return name;
  }
  return "unknown";
}

std::optional<ParticipantFault> ParticipantFaultNamed(const std::string& name) {
  for (const auto& [k, spelt] : kParticipantFaultNames) {
    if (name == spelt) return k;
  }
  return std::nullopt;
}

NumericalFault::NumericalFault(long step, double time_s, const std::string& quantity)
    : std::runtime_error("non-finite " + quantity + " at step " + std::to_string(step) + " (t=" +
                         std::to_string(time_s) + " s)"),
      step_(step),
      quantity_(quantity) {}

void CheckRecordFinite(const StepRecord& r) {
  auto check = [&](bool finite, const char* what) {
    if (!finite) throw NumericalFault(r.step, r.time_s, what);
  };
  check(std::isfinite(r.alpha) && std::isfinite(r.phase_error_norm), "phase error");
  check(r.pose.allFinite(), "robot pose");
  check(r.body_twist.allFinite(), "robot body twist");
  check(r.wrench_requested.allFinite(), "requested body wrench");
  check(r.wheel_torques.allFinite(), "wheel torques");
  check(r.object.position.allFinite() && r.object.velocity.allFinite(), "object state");
  // Margins are +infinity for a robot no row involves (e.g. no obstacles): only NaN is a fault there.
  auto no_nan = [](const Eigen::VectorXd& v) { return !v.array().isNaN().any(); };
  check(no_nan(r.errors.obstacle_margin) && no_nan(r.errors.collision_margin) &&
            no_nan(r.errors.permissible_margin) && r.errors.circle.allFinite() &&
            r.errors.cooperative.allFinite() && r.errors.regulation.allFinite(),
        "task error");
}

}  // namespace caging
