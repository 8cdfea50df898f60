// Festo Robotino dynamics (paper Section 3, re-derived in docs/mathematics.md).
//
// Frames: W is the world (the paper's O), B the robot body (the paper's P). q_W = [x, y, theta] is the pose, the
// body twist is eta_B = R(theta)^T qdot_W = [u, v, omega]. Wheel speeds are phidot = E eta_B; wheel torques
// tau_phi give the body wrench tau_B = E^T tau_phi.
//
// Because three wheels at 120 degrees make the wheel inertia isotropic in the plane, the inertia
// Mbar = diag(m, m, I_z) + E^T M_phi E is diagonal with equal x and y entries, and the dynamics
//   body frame:  Mbar (etadot + S(omega) eta) = tau_B
//   world frame: Mbar qddot_W = R(theta) tau_B
// are the same equations. The controller and the integrator use the world form (a double integrator);
// BodyAcceleration() gives the body form so that a test can hold the two against each other.
#pragma once

#include <Eigen/Core>

namespace caging {

struct RobotParams {
  double mass_kg = 1.0;
  double body_inertia_kgm2 = 0.0083;
  double wheel_inertia_kgm2 = 0.01;
  double body_radius_m = 0.2;
  double wheel_distance_m = 0.132;
  double wheel_radius_m = 0.040;
  double max_wheel_torque_nm = 1.5;
};

class RobotinoModel {
 public:
  explicit RobotinoModel(const RobotParams& params);

  const RobotParams& params() const { return params_; }
  // phidot = E eta_B. Row j: [d_jx, d_jy, b] / r_w with Robotino's drive directions d_j.
  const Eigen::Matrix3d& wheel_matrix() const { return E_; }
  const Eigen::Matrix3d& wheel_matrix_inverse() const { return E_inv_; }
  // Diagonal of Mbar: [m_eff, m_eff, I_eff].
  const Eigen::Vector3d& inertia() const { return inertia_; }

  // tau_phi = E^{-T} tau_B (E is square and invertible).
  Eigen::Vector3d WheelTorquesFromWrench(const Eigen::Vector3d& tau_B) const;
  Eigen::Vector3d WrenchFromWheelTorques(const Eigen::Vector3d& tau_phi) const;
  // Per-wheel clipping at max_wheel_torque_nm: what the motor drivers do.
  Eigen::Vector3d ClipWheelTorques(const Eigen::Vector3d& tau_phi) const;
  // Uniform scaling of the three torques into the limit: keeps the direction of the wrench (the controller's choice).
  Eigen::Vector3d ScaleWheelTorques(const Eigen::Vector3d& tau_phi) const;

  // The safe stop a robot falls back to when it has no valid command (a participant missing, commands stale):
  // tau_B = -Mbar eta_B / time_constant, scaled into the wheel limits. The kinetic energy then decays (as
  // exp(-2 t / time_constant) while no wheel saturates, and monotonically when one does: scaling keeps the wrench
  // opposite to the motion), whatever the robot was doing.
  Eigen::Vector3d SafeStopWheelTorques(const Eigen::Vector3d& eta_B, double time_constant_s) const;

  // Body-frame form: etadot = Mbar^{-1} (tau_B - S(omega) Mbar eta).
  Eigen::Vector3d BodyAcceleration(const Eigen::Vector3d& eta_B, const Eigen::Vector3d& tau_B) const;
  double KineticEnergy(const Eigen::Vector3d& qdot_W) const;

 private:
  RobotParams params_;
  Eigen::Matrix3d E_;
  Eigen::Matrix3d E_inv_;
  Eigen::Vector3d inertia_;
};

// How fast a safe stop brakes: a robot at 0.3 m/s halts within about a second.
constexpr double kSafeStopTimeConstantS = 0.25;

// R(theta) of eq. (1): maps body to world.
Eigen::Matrix3d Rotation(double theta);
// Wraps an angle to (-pi, pi].
double WrapAngle(double angle);

}  // namespace caging
