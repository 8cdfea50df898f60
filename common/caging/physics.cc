#include "caging/physics.h"

#include <algorithm>
#include <stdexcept>

namespace caging {

PhysicsWorld::PhysicsWorld(const RobotinoModel& model, const ObstacleField& obstacles, ObjectParams object,
                           ContactParams contact, int robots)
    : model_(model),
      obstacles_(obstacles),
      object_(object),
      contact_(contact),
      applied_world_(Eigen::VectorXd::Zero(3 * robots)),
      contact_force_(Eigen::VectorXd::Zero(3 * robots)) {
  if (contact.substeps < 1) throw std::invalid_argument("PhysicsWorld: substeps must be at least 1");
}

Eigen::Vector2d PhysicsWorld::DiscDiscForce(const Eigen::Vector2d& p1, const Eigen::Vector2d& v1, double r1,
                                            const Eigen::Vector2d& p2, const Eigen::Vector2d& v2, double r2) const {
  const Eigen::Vector2d offset = p1 - p2;
  const double distance = offset.norm();
  const double penetration = r1 + r2 - distance;
  if (penetration <= 0 || !(distance > 0)) return Eigen::Vector2d::Zero();
  const Eigen::Vector2d n = offset / distance;
  const double approach_speed = -n.dot(v1 - v2);
  // No adhesion: the damper may only add to the spring's push.
  const double magnitude = std::max(0.0, contact_.stiffness_n_per_m * penetration +
                                             contact_.damping_ns_per_m * approach_speed);
  return magnitude * n;
}

Eigen::Vector2d PhysicsWorld::DiscObstacleForce(const Eigen::Vector2d& p, const Eigen::Vector2d& v,
                                                double radius) const {
  Eigen::Vector2d force = Eigen::Vector2d::Zero();
  for (int k = 0; k < obstacles_.size(); ++k) {
    const Proximity prox = obstacles_.Query(k, p);
    const double penetration = radius - prox.distance_m;
    if (penetration <= 0) continue;
    const double approach_speed = -prox.normal.dot(v);
    force += std::max(0.0, contact_.stiffness_n_per_m * penetration + contact_.damping_ns_per_m * approach_speed) *
             prox.normal;
  }
  return force;
}

void PhysicsWorld::Step(double dt, const Eigen::VectorXd& wheel_torques, TeamState* team, ObjectState* object,
                        Eigen::VectorXd* mean_contact_force) {
  const int n = team->robots();
  const double h = dt / contact_.substeps;
  const double r = model_.params().body_radius_m;
  const double R = object_.radius_m;
  const Eigen::Vector3d& inertia = model_.inertia();
  mean_contact_force->setZero();
  for (int sub = 0; sub < contact_.substeps; ++sub) {
    contact_force_.setZero();
    Eigen::Vector2d object_force = DiscObstacleForce(object->position, object->velocity, R);
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector2d p = team->position(i), v = team->velocity(i);
      Eigen::Vector2d f = DiscObstacleForce(p, v, r);
      const Eigen::Vector2d on_robot = DiscDiscForce(p, v, r, object->position, object->velocity, R);
      f += on_robot;
      object_force -= on_robot;
      for (int j = i + 1; j < n; ++j) {
        const Eigen::Vector2d fij = DiscDiscForce(p, v, r, team->position(j), team->velocity(j), r);
        f += fij;
        contact_force_.segment<2>(3 * j) -= fij;
      }
      contact_force_.segment<2>(3 * i) += f;
    }
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector3d tau_phi = model_.ClipWheelTorques(wheel_torques.segment<3>(3 * i));
      const Eigen::Vector3d force = Rotation(team->heading(i)) * model_.WrenchFromWheelTorques(tau_phi);
      team->qdot.segment<3>(3 * i) += h * (force + contact_force_.segment<3>(3 * i)).cwiseQuotient(inertia);
      team->q.segment<3>(3 * i) += h * team->qdot.segment<3>(3 * i);
    }
    // Object: contacts, then Coulomb friction as an impulse that at most stops it.
    Eigen::Vector2d v_trial = object->velocity + h * object_force / object_.mass_kg;
    const double friction_dv = object_.friction_coefficient * kGravity * h;
    const double speed = v_trial.norm();
    object->velocity = speed <= friction_dv ? Eigen::Vector2d::Zero() : Eigen::Vector2d(v_trial * (1 - friction_dv / speed));
    object->position += h * object->velocity;
    *mean_contact_force += contact_force_;
  }
  *mean_contact_force /= contact_.substeps;
}

}  // namespace caging
