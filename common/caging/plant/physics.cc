#include "caging/plant/physics.h"

#include <algorithm>
#include <stdexcept>

namespace caging {

PhysicsWorld::PhysicsWorld(const RobotinoModel& model, const ObstacleField& obstacles, ObjectParams object,
                           ContactParams contact)
    : model_(model),
      obstacles_(obstacles),
      object_(object),
      contact_(contact) {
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

void PhysicsWorld::ComputeContacts(const TeamState& team, const ObjectState& object, Eigen::VectorXd* on_robots,
                                   Eigen::Vector2d* on_object) const {
  const int n = team.robots();
  const double r = model_.params().body_radius_m;
  on_robots->setZero();
  on_object->setZero();
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector2d p = team.position(i), v = team.velocity(i);
    Eigen::Vector2d f = DiscObstacleForce(p, v, r);
    const Eigen::Vector2d from_object = DiscDiscForce(p, v, r, object.position, object.velocity, object_.radius_m);
    f += from_object;
    *on_object -= from_object;
    for (int j = i + 1; j < n; ++j) {
      const Eigen::Vector2d fij = DiscDiscForce(p, v, r, team.position(j), team.velocity(j), r);
      f += fij;
      on_robots->segment<2>(3 * j) -= fij;
    }
    on_robots->segment<2>(3 * i) += f;
  }
}

Eigen::Vector2d PhysicsWorld::ContactOnRobot(const Eigen::Vector2d& p, const Eigen::Vector2d& v,
                                             const ObjectState& object) const {
  const double r = model_.params().body_radius_m;
  return DiscObstacleForce(p, v, r) + DiscDiscForce(p, v, r, object.position, object.velocity, object_.radius_m);
}

void PhysicsWorld::AdvanceObject(double dt, const Eigen::Vector2d& on_object, ObjectState* object) const {
  const double h = dt / contact_.substeps;
  const double friction_dv = object_.friction_coefficient * kGravity * h;
  for (int sub = 0; sub < contact_.substeps; ++sub) {
    const Eigen::Vector2d force = on_object + DiscObstacleForce(object->position, object->velocity, object_.radius_m);
    // Coulomb friction as an impulse that at most stops the object.
    const Eigen::Vector2d v_trial = object->velocity + h * force / object_.mass_kg;
    const double speed = v_trial.norm();
    object->velocity =
        speed <= friction_dv ? Eigen::Vector2d::Zero() : Eigen::Vector2d(v_trial * (1 - friction_dv / speed));
    object->position += h * object->velocity;
  }
}

void PhysicsWorld::Step(double dt, const Eigen::VectorXd& wheel_torques, TeamState* team, ObjectState* object,
                        Eigen::VectorXd* contact_force) {
  ComputeContacts(*team, *object, contact_force, &push_on_object_);
  for (int i = 0; i < team->robots(); ++i) {
    AdvanceRobot(model_, dt, contact_.substeps, wheel_torques.segment<3>(3 * i), contact_force->segment<2>(3 * i),
                 team->q.segment<3>(3 * i), team->qdot.segment<3>(3 * i));
  }
  AdvanceObject(dt, push_on_object_, object);
}

void AdvanceRobot(const RobotinoModel& model, double dt, int substeps, const Eigen::Vector3d& wheel_torques,
                  const Eigen::Vector2d& contact_force, Eigen::Ref<Eigen::Vector3d> q, Eigen::Ref<Eigen::Vector3d> qdot) {
  const double h = dt / substeps;
  const Eigen::Vector3d tau_B = model.WrenchFromWheelTorques(model.ClipWheelTorques(wheel_torques));
  const Eigen::Vector3d contact(contact_force.x(), contact_force.y(), 0.0);
  for (int sub = 0; sub < substeps; ++sub) {
    // The body turns within the period, and the wheels push along the body's axes.
    qdot += h * (Rotation(q.z()) * tau_B + contact).cwiseQuotient(model.inertia());
    q += h * qdot;
  }
}

}  // namespace caging
