// One control step: the active phase's tasks through the priority cascade to every robot's wheel torques.
//
// Inequality tasks (obstacle and collision avoidance, permissible region) keep d >= d_M. Their PD reference u
// (Gains::Reference on e = d - d_M) is used as a lower bound on the row's acceleration, dd/dt2 >= u, so a
// constraint pushes but never pulls, and the bound holds d above d_M with a damped approach. Two passes:
//   1. solve the equality levels alone; read off the acceleration each inequality row would get ("free");
//   2. solve the whole stack; an inequality level is a small QP (hierarchy.h) with the bounds
//      b = f u + (1 - f) min(free, u), f the paper's tanh activation (eq. 15). Rows the free solution would
//      violate (free < u) are locked at what their level gives them (>= b), so that the lower levels that wanted
//      to violate them cannot.
// The bound is continuous where the free solution starts to violate a row (free = u) and where the activation fades
// (f -> 0 gives a bound the free solution meets). What is not continuous is the lock itself: when a row becomes
// needed, lower levels stop acting along it, so its acceleration changes from about `free` to what the levels
// above it leave it, at least b. Holding locked rows at exactly b instead would be continuous, but it also holds
// a robot at a constraint it could leave, and deadlocks the formation (seen in the grip phase with 4 robots).
// See docs/mathematics.md.
//
// The measured contact forces on the robots can be fed forward in the drift (Scene::compensate_contact_forces).
// Each robot's wheel torques are scaled uniformly into the per-wheel limit, which keeps the wrench's direction.
// Real-time safe: Compute() does not allocate.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "caging/hierarchy.h"
#include "caging/phases.h"
#include "caging/robot_model.h"
#include "caging/team_state.h"

namespace caging {

struct ControlOutput {
  Eigen::VectorXd wrench_body;    // tau_B per robot as asked by the cascade, 3n
  Eigen::VectorXd wheel_torques;  // tau_phi per robot after scaling into the limit, 3n
  double phase_error_norm = 0;    // |e_S|_2 of the active phase (eq. 32)
  double alpha = 0;               // eq. (35)
  int rank = 0;                   // directions the stack took
};

// A task's share of |e_S|^2 (eq. 32): equality rows as they are, inequality rows only by their violation
// min(e, 0), tasks outside the phase error (the damping level) nothing.
double PhaseErrorShare(const Task& task, const TaskRows& rows);

class TaskStackController {
 public:
  // Reserves the workspace for every phase so that no step allocates.
  TaskStackController(const RobotinoModel& model, int robots, HierarchyParams params,
                      const std::vector<PhaseStack>& phases, const TaskContext& context_for_sizes);

  // external_force: the world-frame contact force on each robot (3n), used only if feed_forward is set.
  void Compute(const PhaseStack& phase, const TeamState& state, const TaskContext& context,
               const Eigen::VectorXd& external_force, bool feed_forward, ControlOutput* out);

  // The rows of the last Compute, level by level (for logs and tests).
  const TaskRows& rows(int level) const { return rows_[level]; }
  int levels() const { return levels_; }

 private:
  void AddLevels(const PhaseStack& phase, bool with_inequalities);

  const RobotinoModel& model_;
  int robots_;
  PriorityCascade cascade_;
  std::vector<TaskRows> rows_;            // per level
  std::vector<Eigen::VectorXd> drift_;    // per level: Jdot qdot + J M^-1 F_ext
  std::vector<Eigen::VectorXd> edot_;     // per level: J qdot
  std::vector<Eigen::VectorXd> free_;     // per level: pass-1 acceleration of inequality rows
  int levels_ = 0;
  Eigen::VectorXd inertia_;               // 3n diagonal
  Eigen::VectorXd external_acceleration_; // M^-1 F_ext
  Eigen::VectorXd wrench_world_;
  Eigen::VectorXd identity_target_;       // 3n
  Eigen::VectorXd bound_;                 // an inequality level's lower bounds
  Eigen::VectorXi lock_;                  // and which of its rows take their directions regardless
};

}  // namespace caging
