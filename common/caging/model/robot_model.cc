#include "caging/model/robot_model.h"

#include <Eigen/LU>
#include <cmath>
#include <stdexcept>
#include <string>

namespace caging {

namespace {

// Robotino's drive directions (its API's kinematic model), wheels at 60, 180 and 300 degrees.
Eigen::Matrix3d MakeWheelMatrix(double b, double r_w) {
  const double s = std::sqrt(3.0) / 2.0;
  Eigen::Matrix3d E;
  E << -s, 0.5, b,  //
      0.0, -1.0, b,  //
      s, 0.5, b;
  return E / r_w;
}

}  // namespace

RobotinoModel::RobotinoModel(const RobotParams& params) : params_(params) {
  if (!(params.mass_kg > 0) || !(params.body_inertia_kgm2 > 0) || !(params.wheel_inertia_kgm2 >= 0) ||
      !(params.wheel_distance_m > 0) || !(params.wheel_radius_m > 0) || !(params.body_radius_m > 0) ||
      !(params.max_wheel_torque_nm > 0)) {
    throw std::invalid_argument("RobotinoModel: mass, inertias, radii, wheel distance and torque limit must be positive");
  }
  E_ = MakeWheelMatrix(params.wheel_distance_m, params.wheel_radius_m);
  E_inv_ = E_.inverse();
  const Eigen::Matrix3d wheel_inertia = params.wheel_inertia_kgm2 * E_.transpose() * E_;
  // E^T E is diagonal for 120-degree wheels; keep the diagonal (the off-diagonal is round-off).
  inertia_ = Eigen::Vector3d(params.mass_kg, params.mass_kg, params.body_inertia_kgm2) + wheel_inertia.diagonal();
}

Eigen::Vector3d RobotinoModel::WheelTorquesFromWrench(const Eigen::Vector3d& tau_B) const {
  return E_inv_.transpose() * tau_B;
}

Eigen::Vector3d RobotinoModel::WrenchFromWheelTorques(const Eigen::Vector3d& tau_phi) const {
  return E_.transpose() * tau_phi;
}

Eigen::Vector3d RobotinoModel::ClipWheelTorques(const Eigen::Vector3d& tau_phi) const {
  const double limit = params_.max_wheel_torque_nm;
  return tau_phi.cwiseMax(-limit).cwiseMin(limit);
}

Eigen::Vector3d RobotinoModel::ScaleWheelTorques(const Eigen::Vector3d& tau_phi) const {
  const double peak = tau_phi.cwiseAbs().maxCoeff();
  const double limit = params_.max_wheel_torque_nm;
  return peak > limit ? Eigen::Vector3d(tau_phi * (limit / peak)) : tau_phi;
}

Eigen::Vector3d RobotinoModel::SafeStopWheelTorques(const Eigen::Vector3d& eta_B, double time_constant_s) const {
  // The body-frame Coriolis term S(omega) Mbar eta does no work (Mbar's x and y entries are equal), so opposing
  // the momentum alone removes energy.
  const Eigen::Vector3d wrench = -inertia_.cwiseProduct(eta_B) / time_constant_s;
  return ScaleWheelTorques(WheelTorquesFromWrench(wrench));
}

Eigen::Vector3d RobotinoModel::BodyAcceleration(const Eigen::Vector3d& eta_B, const Eigen::Vector3d& tau_B) const {
  const double omega = eta_B.z();
  // S(omega) eta = [-omega v, omega u, 0].
  const Eigen::Vector3d S_eta(-omega * eta_B.y(), omega * eta_B.x(), 0.0);
  const Eigen::Vector3d h = inertia_.cwiseProduct(S_eta);
  return (tau_B - h).cwiseQuotient(inertia_);
}

double RobotinoModel::KineticEnergy(const Eigen::Vector3d& qdot_W) const {
  return 0.5 * qdot_W.dot(inertia_.cwiseProduct(qdot_W));
}

Eigen::Matrix3d Rotation(double theta) {
  const double c = std::cos(theta), s = std::sin(theta);
  Eigen::Matrix3d R;
  R << c, -s, 0, s, c, 0, 0, 0, 1;
  return R;
}

double WrapAngle(double angle) {
  double wrapped = std::remainder(angle, 2.0 * M_PI);  // in [-pi, pi]
  if (wrapped <= -M_PI) wrapped += 2.0 * M_PI;
  return wrapped;
}

}  // namespace caging
