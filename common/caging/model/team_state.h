// The stacked state of the team, xi = [q_0; ...; q_{n-1}] (paper eq. 6), in world coordinates.
#pragma once

#include <Eigen/Core>

namespace caging {

struct TeamState {
  Eigen::VectorXd q;     // [x_i, y_i, theta_i] per robot, world frame.
  Eigen::VectorXd qdot;  // World-frame velocities; the body twist is R(theta)^T qdot_i.

  explicit TeamState(int robots = 0) : q(Eigen::VectorXd::Zero(3 * robots)), qdot(Eigen::VectorXd::Zero(3 * robots)) {}
  int robots() const { return static_cast<int>(q.size() / 3); }
  Eigen::Vector2d position(int i) const { return q.segment<2>(3 * i); }
  Eigen::Vector2d velocity(int i) const { return qdot.segment<2>(3 * i); }
  double heading(int i) const { return q(3 * i + 2); }
};

}  // namespace caging
