// The plant: robots, the caged object and their contacts, advanced one control period at a time.
//
// Robots integrate the world-frame form of their dynamics (robot_model.h) with the wheel torques held over the
// period and clipped per wheel, as motor drivers do. The object is a disc that slides on the ground with Coulomb
// friction and is moved only by contacts. Contacts are penalty springs with damping between discs (robot-robot,
// robot-object) and between a disc and an obstacle (FCL nearest points); they push along the line of centres (or
// the obstacle's normal), so they exert no torque on a robot.
//
// A period is three steps, in this order, which is also how the distributed system divides the work (each robot is
// its own process, the environment owns the object and the contacts):
//   1. ComputeContacts: the environment finds every contact force at the period's start;
//   2. AdvanceRobot: each robot integrates its own dynamics with its wheel torques and its contact force held;
//   3. AdvanceObject: the environment integrates the object with the robots' pushes held, its obstacle contacts
//      and friction evaluated in every sub-step.
// Integration: semi-implicit (symplectic) Euler in `substeps` sub-steps of the period: v += h a(q, v); q += h v.
// For a free robot it is exact in velocity, so kinetic energy is conserved with zero torque. Friction is
// integrated implicitly (stick when the friction impulse can stop the object in a sub-step), so the object rests
// exactly instead of creeping. Holding the robots' contact forces over a period is stable while
// sqrt(stiffness / mass) dt < 2 for the lighter body in contact (0.44 for a robot, 1.0 for the object at 2e4 N/m).
#pragma once

#include <Eigen/Core>

#include "caging/model/obstacles.h"
#include "caging/model/robot_model.h"
#include "caging/model/team_state.h"

namespace caging {

struct ObjectParams {
  double radius_m = 2.25;
  double mass_kg = 2.0;
  double friction_coefficient = 0.3;
};

struct ContactParams {
  double stiffness_n_per_m = 2e4;
  double damping_ns_per_m = 100;
  int substeps = 10;
  double overlap_tolerance_m = 0.01;
};

struct ObjectState {
  Eigen::Vector2d position = Eigen::Vector2d::Zero();
  Eigen::Vector2d velocity = Eigen::Vector2d::Zero();
};

class PhysicsWorld {
 public:
  PhysicsWorld(const RobotinoModel& model, const ObstacleField& obstacles, ObjectParams object,
               ContactParams contact);
  // It refers to the model and the obstacles it was built with: neither copied nor moved.
  PhysicsWorld(const PhysicsWorld&) = delete;
  PhysicsWorld& operator=(const PhysicsWorld&) = delete;

  // One period: the three steps below for the whole team. wheel_torques: 3n, clipped per wheel. Writes the
  // contact force on each robot over the period (world frame, 3n with zero torque rows). Does not allocate.
  void Step(double dt, const Eigen::VectorXd& wheel_torques, TeamState* team, ObjectState* object,
            Eigen::VectorXd* contact_force);

  // The contact forces at a state: on each robot (3n, zero torque rows), and the robots' total push on the object.
  void ComputeContacts(const TeamState& team, const ObjectState& object, Eigen::VectorXd* on_robots,
                       Eigen::Vector2d* on_object) const;
  // The contact force on one robot at p moving at v from the object and the obstacles (not from other robots), as
  // ComputeContacts finds it: what a robot can work out for itself while the environment is silent.
  Eigen::Vector2d ContactOnRobot(const Eigen::Vector2d& p, const Eigen::Vector2d& v, const ObjectState& object) const;
  // The object over dt, pushed by the robots with on_object, its obstacle contacts and friction in sub-steps.
  void AdvanceObject(double dt, const Eigen::Vector2d& on_object, ObjectState* object) const;
  int substeps() const { return contact_.substeps; }

  static constexpr double kGravity = 9.81;

 private:
  Eigen::Vector2d DiscObstacleForce(const Eigen::Vector2d& p, const Eigen::Vector2d& v, double radius) const;
  Eigen::Vector2d DiscDiscForce(const Eigen::Vector2d& p1, const Eigen::Vector2d& v1, double r1,
                                const Eigen::Vector2d& p2, const Eigen::Vector2d& v2, double r2) const;

  const RobotinoModel& model_;
  const ObstacleField& obstacles_;
  Eigen::Vector2d push_on_object_ = Eigen::Vector2d::Zero();
  ObjectParams object_;
  ContactParams contact_;
};

// One robot over dt: the wheel torques (clipped per wheel) and the world-frame contact force held, in `substeps`
// semi-implicit Euler sub-steps. What a robot's own process runs.
void AdvanceRobot(const RobotinoModel& model, double dt, int substeps, const Eigen::Vector3d& wheel_torques,
                  const Eigen::Vector2d& contact_force, Eigen::Ref<Eigen::Vector3d> q, Eigen::Ref<Eigen::Vector3d> qdot);

}  // namespace caging
