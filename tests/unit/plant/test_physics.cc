// Unit tests of the plant (physics.h): free motion, driven motion, friction, contacts and their reactions.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <vector>

#include "caging/model/obstacles.h"
#include "caging/plant/physics.h"
#include "caging/model/robot_model.h"
#include "caging/model/team_state.h"

namespace caging {
namespace {

// E^T tau_phi with the wheel matrix of paper-math.md section 1, written out here.
Eigen::Vector3d NoteWrench(const RobotParams& p, const Eigen::Vector3d& tau_phi) {
  const double s = std::sqrt(3.0) / 2;
  Eigen::Matrix3d E;
  E << -s, 0.5, p.wheel_distance_m, 0.0, -1.0, p.wheel_distance_m, s, 0.5, p.wheel_distance_m;
  E /= p.wheel_radius_m;
  return E.transpose() * tau_phi;
}

ContactParams Contact(int substeps) {
  ContactParams c;
  c.stiffness_n_per_m = 2e4;
  c.damping_ns_per_m = 100;
  c.substeps = substeps;
  return c;
}

ObjectParams Object(double radius, double mass, double friction) { return ObjectParams{radius, mass, friction}; }

double TeamKineticEnergy(const RobotinoModel& model, const TeamState& team) {
  double energy = 0;
  for (int i = 0; i < team.robots(); ++i) energy += model.KineticEnergy(team.qdot.segment<3>(3 * i));
  return energy;
}

Eigen::Vector2d TeamMomentum(const RobotinoModel& model, const TeamState& team) {
  Eigen::Vector2d p = Eigen::Vector2d::Zero();
  for (int i = 0; i < team.robots(); ++i) p += model.inertia()(0) * team.velocity(i);
  return p;
}

Eigen::Vector2d SumOfRobotForces(const Eigen::VectorXd& force) {
  Eigen::Vector2d sum = Eigen::Vector2d::Zero();
  for (int i = 0; i < force.size() / 3; ++i) sum += force.segment<2>(3 * i);
  return sum;
}

const ObstacleField& NoObstacles() {
  static const ObstacleField field({}, 1.0);
  return field;
}

TEST(Physics, FreeMotionConservesEnergyAndVelocity) {
  const RobotinoModel model{RobotParams{}};
  PhysicsWorld world(model, NoObstacles(), Object(0.5, 2.0, 0.3), Contact(10));
  TeamState team(3);
  team.q << 0, 0, 0.1, 10, 0, -1.0, 0, 10, 2.0;
  team.qdot << 0.3, -0.2, 0.0,  // translating
      0.1, 0.4, 3.0,            // translating and spinning
      0.0, 0.0, -1.5;           // spinning on the spot
  ObjectState object;
  object.position = Eigen::Vector2d(50, 50);
  const TeamState start = team;
  const double energy = TeamKineticEnergy(model, team);
  Eigen::VectorXd force(9);
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(9);
  const int steps = 10000;
  const double dt = 0.01;
  for (int k = 0; k < steps; ++k) {
    world.Step(dt, zero, &team, &object, &force);
    ASSERT_EQ(force.cwiseAbs().maxCoeff(), 0.0) << "unexpected contact at step " << k;
  }
  EXPECT_NEAR(TeamKineticEnergy(model, team), energy, 1e-12 * energy);
  EXPECT_LT((team.qdot - start.qdot).cwiseAbs().maxCoeff(), 1e-15);
  // Uniform motion: q(T) = q(0) + T qdot.
  EXPECT_LT((team.q - (start.q + steps * dt * start.qdot)).cwiseAbs().maxCoeff(), 1e-8);
  // The object, untouched and at rest, stays where it was.
  EXPECT_EQ(object.position, Eigen::Vector2d(50, 50));
  EXPECT_EQ(object.velocity, Eigen::Vector2d::Zero());
}

TEST(Physics, ConstantWheelTorquesGiveWorldAcceleration) {
  const RobotParams params;
  const RobotinoModel model{params};
  const Eigen::Vector3d m = model.inertia();
  const double theta0 = 0.7, dt = 0.01;
  // tau_phi summing to zero exerts no body torque, so the heading stays fixed and the acceleration is constant.
  {
    PhysicsWorld world(model, NoObstacles(), Object(0.5, 2.0, 0.3), Contact(10));
    TeamState team(1);
    team.q << 1.0, 2.0, theta0;
    team.qdot << 0.2, -0.1, 0.0;
    const TeamState start = team;
    const Eigen::Vector3d tau(0.5, -0.2, -0.3);
    const Eigen::Vector3d a = (Rotation(theta0) * NoteWrench(params, tau)).cwiseQuotient(m);
    EXPECT_NEAR(a(2), 0.0, 1e-12);
    ObjectState object;
    object.position = Eigen::Vector2d(50, 50);
    Eigen::VectorXd force(3);
    world.Step(dt, tau, &team, &object, &force);
    EXPECT_LT((team.qdot - (start.qdot + dt * a)).norm(), 1e-12);
    // Semi-implicit Euler over N sub-steps of h: q = q0 + dt qdot0 + h^2 a N (N + 1) / 2.
    const double h = dt / 10;
    EXPECT_LT((team.q - (start.q + dt * start.qdot + h * h * 55 * a)).norm(), 1e-12);
    for (int k = 1; k < 100; ++k) world.Step(dt, tau, &team, &object, &force);
    EXPECT_LT((team.qdot - (start.qdot + 100 * dt * a)).norm(), 1e-10);
    EXPECT_NEAR(team.heading(0), theta0, 1e-12);
  }
  // Any torques, one sub-step: qdot = qdot0 + dt R(theta0) E^T tau / Mbar, torque included.
  {
    PhysicsWorld world(model, NoObstacles(), Object(0.5, 2.0, 0.3), Contact(1));
    TeamState team(1);
    team.q << 0.0, 0.0, theta0;
    team.qdot << 0.0, 0.3, 0.5;
    const TeamState start = team;
    const Eigen::Vector3d tau(0.9, 0.4, -0.2);
    ObjectState object;
    object.position = Eigen::Vector2d(50, 50);
    Eigen::VectorXd force(3);
    world.Step(dt, tau, &team, &object, &force);
    const Eigen::Vector3d a = (Rotation(theta0) * NoteWrench(params, tau)).cwiseQuotient(m);
    EXPECT_GT(std::abs(a(2)), 0.1);
    EXPECT_LT((team.qdot - (start.qdot + dt * a)).norm(), 1e-12);
  }
  // Torques beyond the limit are clipped per wheel (1.5 N m).
  {
    PhysicsWorld world(model, NoObstacles(), Object(0.5, 2.0, 0.3), Contact(1));
    TeamState team(1);
    team.q << 0.0, 0.0, theta0;
    ObjectState object;
    object.position = Eigen::Vector2d(50, 50);
    Eigen::VectorXd force(3);
    world.Step(dt, Eigen::Vector3d(3.0, 0.7, -4.0), &team, &object, &force);
    const Eigen::Vector3d a = (Rotation(theta0) * NoteWrench(params, Eigen::Vector3d(1.5, 0.7, -1.5))).cwiseQuotient(m);
    EXPECT_LT((team.qdot - dt * a).norm(), 1e-12);
  }
}

TEST(Physics, ObjectWithFrictionComesToRestAndStays) {
  const RobotinoModel model{RobotParams{}};
  const double mu = 0.3;
  PhysicsWorld world(model, NoObstacles(), Object(0.5, 2.0, mu), Contact(10));
  TeamState team(1);
  team.q << -20.0, -20.0, 0.0;
  ObjectState object;
  const Eigen::Vector2d v0(1.0, 0.5);
  object.velocity = v0;
  Eigen::VectorXd force(3);
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(3);
  const double dt = 0.01;
  // Stops after |v0| / (mu g) = 0.38 s.
  for (int k = 0; k < 50; ++k) world.Step(dt, zero, &team, &object, &force);
  EXPECT_EQ(object.velocity, Eigen::Vector2d::Zero());
  const Eigen::Vector2d rest = object.position;
  // Slid v0^2 / (2 mu g) along v0, up to the sub-step (h |v0| = 1.1e-3).
  const double expected = v0.squaredNorm() / (2 * mu * PhysicsWorld::kGravity);
  EXPECT_NEAR(rest.norm(), expected, 2e-3);
  EXPECT_NEAR(rest.normalized().dot(v0.normalized()), 1.0, 1e-12);
  for (int k = 0; k < 1000; ++k) {
    world.Step(dt, zero, &team, &object, &force);
    ASSERT_EQ(object.velocity, Eigen::Vector2d::Zero());
  }
  EXPECT_EQ(object.position, rest);
}

TEST(Physics, RobotPushesObjectWithConsistentMomentum) {
  // One sub-step per step, so that each step's contact force (mean_contact_force) is the one that was applied.
  const RobotParams params;
  const RobotinoModel model{params};
  const double mu = 0.3, mass = 2.0, R = 0.5, h = 1e-3;
  PhysicsWorld world(model, NoObstacles(), Object(R, mass, mu), Contact(1));
  TeamState team(1);
  team.q << -(R + params.body_radius_m) - 0.01, 0.0, 0.0;
  team.qdot << 0.3, 0.0, 0.0;
  ObjectState object;
  // A forward body push of 20 N (heading 0: also the world force).
  const Eigen::Vector3d tau = model.WheelTorquesFromWrench(Eigen::Vector3d(20.0, 0.0, 0.0));
  const Eigen::Vector2d applied = NoteWrench(params, tau).head<2>();
  ASSERT_LT((applied - Eigen::Vector2d(20.0, 0.0)).norm(), 1e-9);
  const double m_robot = model.inertia()(0);
  const double friction_limit = mu * mass * PhysicsWorld::kGravity * h;
  Eigen::VectorXd force(3);
  int contact_steps = 0, sliding_steps = 0;
  for (int k = 0; k < 1000; ++k) {
    const Eigen::Vector2d v_robot = team.velocity(0), v_object = object.velocity;
    world.Step(h, tau, &team, &object, &force);
    const Eigen::Vector2d on_robot = force.head<2>();
    EXPECT_EQ(force(2), 0.0);  // contacts push along the line of centres: no torque
    if (on_robot.norm() > 0) ++contact_steps;
    // Robot: Newton with the applied and the contact force.
    EXPECT_LT((m_robot * (team.velocity(0) - v_robot) - h * (applied + on_robot)).norm(), 1e-10);
    // The pair: its momentum changes by the applied impulse plus friction; friction is at most mu m g h, and
    // exactly that, against the motion, while the object slides.
    const Eigen::Vector2d pair_change = m_robot * (team.velocity(0) - v_robot) + mass * (object.velocity - v_object);
    const Eigen::Vector2d friction = pair_change - h * applied;
    EXPECT_LE(friction.norm(), friction_limit * (1 + 1e-9) + 1e-12);
    if (object.velocity.norm() > 0) {
      ++sliding_steps;
      EXPECT_NEAR(friction.norm(), friction_limit, 1e-9 * friction_limit + 1e-12);
      EXPECT_NEAR(friction.normalized().dot(object.velocity.normalized()), -1.0, 1e-9);
    }
  }
  EXPECT_GT(contact_steps, 100);
  EXPECT_GT(sliding_steps, 100);
  EXPECT_GT(object.position.x(), 0.1);            // it was pushed
  EXPECT_NEAR(object.position.y(), 0.0, 1e-12);   // straight ahead
  EXPECT_GT(object.velocity.x(), 0.0);
}

TEST(Physics, ContactForcesAreEqualAndOpposite) {
  // No friction, no obstacles: over each step the object's momentum change is minus the robots' total contact
  // impulse, and the total momentum of robots and object is conserved.
  const RobotinoModel model{RobotParams{}};
  const double mass = 2.0, R = 0.5, dt = 0.01;
  PhysicsWorld world(model, NoObstacles(), Object(R, mass, 0.0), Contact(10));
  TeamState team(3);
  const double rho = R + 0.2 - 0.01;  // every robot slightly in contact with the object
  const double angles[3] = {0.0, 32 * M_PI / 180, 200 * M_PI / 180};  // robots 0 and 1 also touch each other
  for (int i = 0; i < 3; ++i) {
    team.q.segment<2>(3 * i) = rho * Eigen::Vector2d(std::cos(angles[i]), std::sin(angles[i]));
    team.qdot.segment<2>(3 * i) = -0.4 * Eigen::Vector2d(std::cos(angles[i]), std::sin(angles[i]));
  }
  ASSERT_LT((team.position(0) - team.position(1)).norm(), 0.4);
  ObjectState object;
  object.velocity = Eigen::Vector2d(0.1, -0.05);
  const Eigen::Vector2d total = TeamMomentum(model, team) + mass * object.velocity;
  Eigen::VectorXd force(9);
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(9);
  double largest = 0;
  for (int k = 0; k < 50; ++k) {
    const Eigen::Vector2d v_object = object.velocity;
    world.Step(dt, zero, &team, &object, &force);
    const Eigen::Vector2d robots = SumOfRobotForces(force);
    largest = std::max(largest, force.cwiseAbs().maxCoeff());
    EXPECT_LT((mass * (object.velocity - v_object) + dt * robots).norm(), 1e-9) << k;
    EXPECT_LT((TeamMomentum(model, team) + mass * object.velocity - total).norm(), 1e-9) << k;
  }
  EXPECT_GT(largest, 10.0);  // the contacts were real
  // Two robots alone: their mean contact forces cancel.
  PhysicsWorld pair(model, NoObstacles(), Object(R, mass, 0.0), Contact(10));
  TeamState two(2);
  two.q << 0.0, 0.0, 0.0, 0.39, 0.05, 0.0;
  two.qdot << 0.2, 0.0, 0.0, -0.2, 0.0, 0.0;
  ObjectState far;
  far.position = Eigen::Vector2d(30, 30);
  Eigen::VectorXd f2(6);
  pair.Step(dt, Eigen::VectorXd::Zero(6), &two, &far, &f2);
  EXPECT_GT(f2.head<2>().norm(), 1.0);
  EXPECT_LT((f2.head<2>() + f2.segment<2>(3)).norm(), 1e-9);
}

TEST(Physics, DiscDoesNotPassThroughCylinder) {
  const RobotParams params;
  const RobotinoModel model{params};
  ObstacleSpec cylinder;
  cylinder.name = "C";
  cylinder.kind = ObstacleSpec::Kind::kCylinder;
  cylinder.cylinder = CylinderShape{Eigen::Vector2d(0.0, 0.0), 1.0};
  const ObstacleField field({cylinder}, 1.0);
  PhysicsWorld world(model, field, Object(0.5, 2.0, 0.0), Contact(10));
  TeamState team(1);
  // On the axis (so it cannot slide round the frictionless cylinder), starting 5 cm from contact, at rest.
  team.q << -1.25, 0.0, 0.0;
  // Full torque forward (65 N along body x), for 5 s.
  const Eigen::Vector3d tau(-1.5, 0.0, 1.5);
  ASSERT_GT(NoteWrench(params, tau)(0), 60.0);
  ObjectState object;
  object.position = Eigen::Vector2d(-20, -20);
  object.velocity = Eigen::Vector2d(0.0, 0.0);
  Eigen::VectorXd force(3);
  double closest = INFINITY;
  for (int k = 0; k < 500; ++k) {
    world.Step(0.01, tau, &team, &object, &force);
    const double gap = (team.position(0) - cylinder.cylinder.center).norm() - 1.0;
    closest = std::min(closest, gap);
    ASSERT_GT(gap, params.body_radius_m - 0.05) << "step " << k;
  }
  EXPECT_LT(closest, params.body_radius_m);  // it was pressed against the surface
  EXPECT_LT(team.position(0).x(), 0.0);      // and is still on its own side
  // The object thrown at the cylinder bounces off.
  PhysicsWorld world2(model, field, Object(0.5, 2.0, 0.0), Contact(10));
  TeamState away(1);
  away.q << 20.0, 20.0, 0.0;
  ObjectState thrown;
  thrown.position = Eigen::Vector2d(3.0, 0.0);
  thrown.velocity = Eigen::Vector2d(-3.0, 0.0);
  for (int k = 0; k < 300; ++k) {
    world2.Step(0.01, Eigen::Vector3d::Zero(), &away, &thrown, &force);
    ASSERT_GT((thrown.position - cylinder.cylinder.center).norm() - 1.0, 0.5 - 0.05) << "step " << k;
  }
  EXPECT_GT(thrown.velocity.x(), 0.0);
}

// What a robot works out alone when the environment is silent is what the environment would have measured for it:
// the same contact law with the object and the obstacles.
TEST(Physics, ContactOnOneRobotIsWhatComputeContactsGivesIt) {
  const RobotinoModel model{RobotParams{}};
  ObstacleSpec cylinder;
  cylinder.name = "C";
  cylinder.kind = ObstacleSpec::Kind::kCylinder;
  cylinder.cylinder = CylinderShape{Eigen::Vector2d(0.0, 0.0), 1.0};
  const ObstacleField field({cylinder}, 1.0);
  const PhysicsWorld world(model, field, Object(0.5, 2.0, 0.3), Contact(10));
  TeamState team(1);
  ObjectState object;
  object.velocity = Eigen::Vector2d(0.1, -0.2);
  Eigen::VectorXd on_robots(3);
  Eigen::Vector2d on_object;
  // Touching the object only, the cylinder only, both, neither; moving.
  for (const auto& [robot, object_at] : std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>>{
           {{-1.6, 0.0}, {-1.6, 0.68}}, {{-1.15, 0.0}, {5.0, 5.0}}, {{-1.15, 0.1}, {-1.15, 0.75}}, {{3, 3}, {5, 5}}}) {
    team.q << robot.x(), robot.y(), 0.3;
    team.qdot << 0.2, -0.1, 0.5;
    object.position = object_at;
    world.ComputeContacts(team, object, &on_robots, &on_object);
    const Eigen::Vector2d alone = world.ContactOnRobot(team.position(0), team.velocity(0), object);
    EXPECT_NEAR((alone - on_robots.head<2>()).norm(), 0.0, 1e-12) << robot.transpose();
  }
  team.q << -1.6, 0.0, 0.0;
  object.position = Eigen::Vector2d(-1.6, 0.68);
  EXPECT_GT(world.ContactOnRobot(team.position(0), team.velocity(0), object).norm(), 100.0);  // it does touch
}

// The safe stop a robot holds when it has no valid command: whatever it was doing, its kinetic energy falls in every
// period (also while a wheel saturates) and it comes to rest.
TEST(Physics, SafeStopBringsARobotToRestWithEnergyFallingEveryPeriod) {
  const RobotinoModel model{RobotParams{}};
  for (const Eigen::Vector3d& start : {Eigen::Vector3d(0.5, -0.3, 2.0), Eigen::Vector3d(3.0, 0.0, 0.0),
                                       Eigen::Vector3d(0.0, 0.0, -6.0), Eigen::Vector3d(0.05, 0.02, 0.1)}) {
    Eigen::Vector3d q(1.0, 2.0, 0.7), qdot = start;
    double energy = model.KineticEnergy(qdot);
    const double initial = energy;
    bool saturated = false;
    for (int k = 0; k < 300; ++k) {
      const Eigen::Vector3d twist = Rotation(q.z()).transpose() * qdot;
      const Eigen::Vector3d tau = model.SafeStopWheelTorques(twist, kSafeStopTimeConstantS);
      saturated |= tau.cwiseAbs().maxCoeff() >= model.params().max_wheel_torque_nm - 1e-12;
      ASSERT_LE(tau.cwiseAbs().maxCoeff(), model.params().max_wheel_torque_nm + 1e-12);
      AdvanceRobot(model, 0.01, 10, tau, Eigen::Vector2d::Zero(), q, qdot);
      const double now = model.KineticEnergy(qdot);
      ASSERT_LT(now, energy + 1e-15) << "period " << k << " from " << start.transpose();
      energy = now;
    }
    EXPECT_LT(energy, 1e-6 * initial) << "not at rest after 3 s from " << start.transpose();
    if (start.x() == 3.0) {
      EXPECT_TRUE(saturated) << "the fast start should saturate a wheel";
    }
  }
}

}  // namespace
}  // namespace caging
