#include "caging/mission/measurement_faults.h"

#include <algorithm>

#include <cmath>
#include <map>
#include <utility>

namespace caging {

namespace {

bool InScope(const MeasurementFault& fault, int robot) { return fault.robot < 0 || fault.robot == robot; }

bool InWindow(const MeasurementFault& fault, double t) { return t >= fault.t0_s && t < fault.t1_s; }

}  // namespace

const char* FaultKindName(FaultKind kind) {
  switch (kind) {
    case FaultKind::kDrop: return "drop";
    case FaultKind::kStale: return "stale";
    case FaultKind::kSpurious: return "spurious";
  }
  return "?";
}

namespace {

// What is wrong with a fault for a team of `robots`, or "" if nothing is.
std::string Problem(const MeasurementFault& fault, int robots) {
  if (fault.robot < -1 || fault.robot >= robots) {
    return "the robot must be robots (every one) or robot-K with K below the team's " + std::to_string(robots);
  }
  if (!std::isfinite(fault.t0_s) || !std::isfinite(fault.t1_s) || !(fault.t0_s >= 0) || !(fault.t1_s > fault.t0_s)) {
    return "needs finite times 0 <= t0 < t1";
  }
  if (!(fault.probability >= 0 && fault.probability <= 1)) return "p must lie in [0, 1]";
  if (!std::isfinite(fault.sigma_xy_m) || !std::isfinite(fault.sigma_theta_rad) || fault.sigma_xy_m < 0 ||
      fault.sigma_theta_rad < 0) {
    return "sigma_xy and sigma_theta must be finite and >= 0";
  }
  return "";
}

}  // namespace

void ValidateFault(const MeasurementFault& fault, int robots) {
  const std::string problem = Problem(fault, robots);
  if (!problem.empty()) throw FaultSpecError("fault '" + FaultSpecString(fault) + "': " + problem);
}

MeasurementFault MeasurementFaultOf(const FaultSpec& spec) {
  const auto fail = [&](const std::string& what) { return FaultSpecError("fault '" + spec.text + "': " + what); };
  MeasurementFault fault;
  switch (spec.kind) {
    case ParticipantFault::kDrop: fault.kind = FaultKind::kDrop; break;
    case ParticipantFault::kStale: fault.kind = FaultKind::kStale; break;
    case ParticipantFault::kSpurious: fault.kind = FaultKind::kSpurious; break;
    default: throw fail("not a measurement fault: drop, stale or spurious");
  }
  if (!spec.at_s) throw fail("needs the window's start @T");
  fault.robot = MeasuredRobot(spec.target).value_or(-1);  // the grammar checked the target
  fault.t0_s = *spec.at_s;
  fault.t1_s = *spec.at_s + spec.duration_s;
  fault.probability = fault.kind == FaultKind::kStale ? 1.0 : spec.value;
  fault.sigma_xy_m = spec.sigma_xy_m;
  fault.sigma_theta_rad = spec.sigma_theta_rad;
  // Ranges that need no team size (the robot index is checked against the team by the channel).
  const std::string problem = Problem(fault, 1000001);
  if (!problem.empty()) throw fail(problem);
  return fault;
}

MeasurementFault ParseMeasurementFault(const std::string& text) { return MeasurementFaultOf(ParseFaultSpec(text)); }

std::string FaultSpecString(const MeasurementFault& fault) {
  std::string s = FaultKindName(fault.kind);
  s += ":" + (fault.robot < 0 ? std::string("robots") : RobotName(fault.robot));
  s += "@" + FaultNumber(fault.t0_s) + "+" + FaultNumber(fault.t1_s - fault.t0_s);
  if (fault.kind != FaultKind::kStale) s += "=" + FaultNumber(fault.probability);
  if (fault.kind == FaultKind::kSpurious) {
    s += ",sigma_xy=" + FaultNumber(fault.sigma_xy_m) + ",sigma_theta=" + FaultNumber(fault.sigma_theta_rad);
  }
  return s;
}

MeasurementChannel::MeasurementChannel(int robots, std::vector<MeasurementFault> faults, std::uint64_t seed)
    : faults_(std::move(faults)),
      rng_(seed),
      observed_(robots),
      held_(robots),
      frozen_(robots * static_cast<int>(faults_.size())),
      frozen_taken_(faults_.size(), 0),
      faulted_(robots, 0) {
  for (const MeasurementFault& fault : faults_) ValidateFault(fault, robots);
}

double MeasurementChannel::Uniform() { return Uniform01(rng_); }

double MeasurementChannel::Gaussian() {
  // Box-Muller with one of its two outputs: u1 in (0, 1] keeps the logarithm finite.
  const double u1 = 1.0 - Uniform();
  const double u2 = Uniform();
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
}

const TeamState& MeasurementChannel::Observe(long step, double t, const TeamState& truth) {
  if (faults_.empty()) return truth;
  if (step == last_step_) return observed_;
  if (step < last_step_) throw std::logic_error("MeasurementChannel::Observe: steps went backwards");
  const int n = truth.robots();
  if (n != observed_.robots()) throw std::invalid_argument("MeasurementChannel::Observe: team size changed");
  // The robots' start poses are known: before the first period the last sample "received" is the truth.
  if (last_step_ < 0) held_ = truth;
  last_step_ = step;
  observed_.q = truth.q;
  observed_.qdot = truth.qdot;
  for (int i = 0; i < n; ++i) faulted_[i] = 0;

  // Faults apply in their order to the measurement built so far.
  for (size_t f = 0; f < faults_.size(); ++f) {
    const MeasurementFault& fault = faults_[f];
    if (!InWindow(fault, t)) continue;
    for (int i = 0; i < n; ++i) {
      if (!InScope(fault, i)) continue;
      switch (fault.kind) {
        case FaultKind::kDrop:
          if (Uniform() < fault.probability) {
            observed_.q.segment<3>(3 * i) = held_.q.segment<3>(3 * i);
            observed_.qdot.segment<3>(3 * i) = held_.qdot.segment<3>(3 * i);
            faulted_[i] = 1;
          }
          break;
        case FaultKind::kStale: {
          const int slot = static_cast<int>(f) * n + i;
          if (!frozen_taken_[f]) {
            frozen_.q.segment<3>(3 * slot) = observed_.q.segment<3>(3 * i);
            frozen_.qdot.segment<3>(3 * slot) = observed_.qdot.segment<3>(3 * i);
          }
          observed_.q.segment<3>(3 * i) = frozen_.q.segment<3>(3 * slot);
          observed_.qdot.segment<3>(3 * i) = frozen_.qdot.segment<3>(3 * slot);
          faulted_[i] = 1;
          break;
        }
        case FaultKind::kSpurious: {
          const double u = Uniform();
          const double gx = Gaussian(), gy = Gaussian(), gt = Gaussian();  // drawn whatever u is
          if (u < fault.probability) {
            observed_.q(3 * i) += fault.sigma_xy_m * gx;
            observed_.q(3 * i + 1) += fault.sigma_xy_m * gy;
            observed_.q(3 * i + 2) += fault.sigma_theta_rad * gt;
            faulted_[i] = 1;
          }
          break;
        }
      }
    }
    if (fault.kind == FaultKind::kStale) frozen_taken_[f] = 1;
  }
  // What was received this period is what a later dropped sample falls back on.
  held_.q = observed_.q;
  held_.qdot = observed_.qdot;
  return observed_;
}

void StuckMeasurementCheck::Observe(const TeamState& measured, double dt_s) {
  constexpr double kMoved = 1e-9;  // m or rad over a period: far below any motion the controller commands
  for (int i = 0; i < measured.robots(); ++i) {
    const bool same_pose = have_previous_ && measured.q.segment<3>(3 * i) == previous_.q.segment<3>(3 * i);
    const bool says_it_moves = measured.qdot.segment<3>(3 * i).cwiseAbs().maxCoeff() * dt_s > kMoved;
    stuck_[i] = same_pose && says_it_moves;
  }
  previous_ = measured;
  have_previous_ = true;
}

void StuckMeasurementCheck::Forget() {
  std::fill(stuck_.begin(), stuck_.end(), 0);
  have_previous_ = false;
}

}  // namespace caging
