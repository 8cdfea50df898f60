#include "caging/mission/mission_types.h"

#include <algorithm>
#include <cmath>
#include <utility>

namespace caging {

namespace {

constexpr std::pair<ParticipantFault, const char*> kParticipantFaultNames[] = {
    {ParticipantFault::kKill, "kill"}, {ParticipantFault::kFreeze, "freeze"}, {ParticipantFault::kDelay, "delay"},
    {ParticipantFault::kDrop, "drop"}, {ParticipantFault::kStale, "stale"},   {ParticipantFault::kSpin, "spin"},
    {ParticipantFault::kCrash, "crash"}, {ParticipantFault::kSpurious, "spurious"}};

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

std::string RobotName(int robot) { return "robot-" + std::to_string(robot); }

std::optional<int> RobotNamed(const std::string& name) {
  const std::string prefix = "robot-";
  const std::string digits = name.substr(std::min(name.size(), prefix.size()));
  if (name.compare(0, prefix.size(), prefix) != 0 || digits.empty() || digits.size() > 9 ||
      (digits.size() > 1 && digits[0] == '0')) {
    return std::nullopt;
  }
  int robot = 0;
  for (char c : digits) {
    if (c < '0' || c > '9') return std::nullopt;
    robot = robot * 10 + (c - '0');
  }
  return robot;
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
