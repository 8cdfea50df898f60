// The plant: robots, the caged object and their contacts, advanced one control period at a time.
//
// Robots integrate the world-frame form of their dynamics (robot_model.h) with the wheel torques held over the
// period and clipped per wheel, as motor drivers do. The object is a disc that slides on the ground with Coulomb
// friction and is moved only by contacts. Contacts are penalty springs with damping between discs (robot-robot,
// robot-object) and between a disc and an obstacle (FCL nearest points); they push along the line of centres (or
// the obstacle's normal), so they exert no torque on a robot.
//
// Integration: semi-implicit (symplectic) Euler in `substeps` sub-steps of the period: v += h a(q, v); q += h v.
// For a free robot it is exact in velocity, so kinetic energy is conserved with zero torque. Friction is
// integrated implicitly (stick when the friction impulse can stop the object in a sub-step), so the object rests
// exactly instead of creeping.
#pragma once

#include <Eigen/Core>

#include "caging/obstacles.h"
#include "caging/robot_model.h"
#include "caging/scene.h"
#include "caging/team_state.h"

namespace caging {

struct ObjectState {
  Eigen::Vector2d position = Eigen::Vector2d::Zero();
  Eigen::Vector2d velocity = Eigen::Vector2d::Zero();
};

class PhysicsWorld {
 public:
  PhysicsWorld(const RobotinoModel& model, const ObstacleField& obstacles, ObjectParams object,
               ContactParams contact, int robots);

  // Advances by dt. wheel_torques: 3n, clipped here. Writes the contact force on each robot averaged over the
  // period (world frame, 3n with zero torque rows) into mean_contact_force. Does not allocate.
  void Step(double dt, const Eigen::VectorXd& wheel_torques, TeamState* team, ObjectState* object,
            Eigen::VectorXd* mean_contact_force);

  static constexpr double kGravity = 9.81;

 private:
  Eigen::Vector2d DiscObstacleForce(const Eigen::Vector2d& p, const Eigen::Vector2d& v, double radius) const;
  Eigen::Vector2d DiscDiscForce(const Eigen::Vector2d& p1, const Eigen::Vector2d& v1, double r1,
                                const Eigen::Vector2d& p2, const Eigen::Vector2d& v2, double r2) const;

  const RobotinoModel& model_;
  const ObstacleField& obstacles_;
  ObjectParams object_;
  ContactParams contact_;
  Eigen::VectorXd applied_world_;  // R(theta) E^T tau_phi per robot
  Eigen::VectorXd contact_force_;  // per sub-step
};

}  // namespace caging
