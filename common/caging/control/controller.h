// One control step: the active phase's tasks through the hierarchical QP (hierarchy.h) to every robot's wheel
// torques.
//
// Inequality tasks (obstacle and collision avoidance, permissible region) keep d >= d_M. Their PD reference u
// (Gains::Reference on e = d - d_M) is a lower bound on the row's acceleration, dd/dt2 >= b, so a constraint
// pushes but never pulls, and the bound holds d above d_M with a damped approach. The bound fades in with the
// paper's tanh activation f (eq. 15), from what the equality levels alone would give the row ("free") to u:
//   1. solve the equality levels alone; read off each inequality row's acceleration, `free`;
//   2. solve the whole stack, each inequality level with b = f u + (1 - f) min(free, u).
// A row that the equality levels already keep (free >= u) gets b = u. The bound is continuous where the free
// solution starts to violate a row (free = u) and where the activation fades (f -> 0 gives a bound the free
// solution meets). The hierarchy then keeps every row of a level at least at what its level reached: no lower
// level can push a higher inequality below its bound. See docs/mathematics.md, section 6.
//
// The measured contact forces on the robots can be fed forward in the drift (Scene::compensate_contact_forces).
// Each robot's wheel torques are scaled uniformly into the per-wheel limit, which keeps the wrench's direction.
// Real-time safe: Compute() does not allocate.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "caging/control/hierarchy.h"
#include "caging/control/tasks.h"
#include "caging/model/robot_model.h"
#include "caging/model/team_state.h"

namespace caging {

struct ControlOutput {
  Eigen::VectorXd wrench_body;    // tau_B per robot as asked by the cascade, 3n
  Eigen::VectorXd wheel_torques;  // tau_phi per robot after scaling into the limit, 3n
  double phase_error_norm = 0;    // |e_S|_2 of the active phase (eq. 32)
  int rank = 0;                   // directions the stack took
};

// A task's share of |e_S|^2 (eq. 32): equality rows as they are, inequality rows only by their violation
// min(e, 0), tasks outside the phase error (the damping level) nothing.
double PhaseErrorShare(const Task& task, const TaskRows& rows);

// Every level of `stack` evaluated at `state` into rows[l], with edot[l] = J qdot and drift[l] = Jdot qdot +
// J external_acceleration (all reserved for the stack's largest rows); returns |e_S|^2 (eq. 32). No allocation.
double EvaluateLevels(const TaskStack& stack, const TeamState& state, const TaskContext& context,
                      double min_activation, const Eigen::VectorXd& external_acceleration, std::vector<TaskRows>* rows,
                      std::vector<Eigen::VectorXd>* edot, std::vector<Eigen::VectorXd>* drift);
// out's body wrenches and wheel torques (scaled into the limit) of the world-frame wrench, and its phase error.
void FillControlOutput(const RobotinoModel& model, const TeamState& state, const Eigen::VectorXd& wrench_world,
                       double error_sq, int rank, ControlOutput* out);

class TaskStackController {
 public:
  // Reserves the workspace for every stack it will be given so that no step allocates.
  TaskStackController(const RobotinoModel& model, int robots, HierarchyParams params,
                      const std::vector<const TaskStack*>& stacks, const TaskContext& context_for_sizes);
  // It refers to the model it was built with: neither copied nor moved.
  TaskStackController(const TaskStackController&) = delete;
  TaskStackController& operator=(const TaskStackController&) = delete;

  // external_force: the world-frame contact force on each robot (3n), used only if feed_forward is set.
  void Compute(const TaskStack& stack, const TeamState& state, const TaskContext& context,
               const Eigen::VectorXd& external_force, bool feed_forward, ControlOutput* out);

  // The rows of the last Compute, level by level (for logs and tests), with the drift of each row and what the
  // hierarchy was asked: an equality row's target acceleration, an inequality row's lower bound b.
  const TaskRows& rows(int level) const { return rows_[level]; }
  const Eigen::VectorXd& drift(int level) const { return drift_[level]; }
  const Eigen::VectorXd& asked(int level) const { return asked_[level]; }
  int levels() const { return levels_; }
  // The wheels' torque limits of the last Compute, the highest inequality level (in qddot, drift 0).
  const Eigen::MatrixXd& limit_rows() const { return limit_J_; }
  const Eigen::VectorXd& limit_bound() const { return limit_bound_; }
  // The world-frame wrench of the last Compute, before the wheel torques are scaled into their limit.
  const Eigen::VectorXd& wrench_world() const { return wrench_world_; }
  const Eigen::VectorXd& inertia() const { return inertia_; }
  const HierarchicalQp& hierarchy() const { return hierarchy_; }

 private:
  void AddLevels(const TaskStack& stack, bool with_inequalities);
  void LoadWheelLimits(const TeamState& state);
  static constexpr int kLimitRowsPerRobot = 6;  // each wheel's torque from above and from below

  const RobotinoModel& model_;
  int robots_;
  HierarchicalQp hierarchy_;
  std::vector<TaskRows> rows_;            // per level
  std::vector<Eigen::VectorXd> drift_;    // per level: Jdot qdot + J M^-1 F_ext
  std::vector<Eigen::VectorXd> edot_;     // per level: J qdot
  std::vector<Eigen::VectorXd> free_;     // per level: pass-1 acceleration of inequality rows
  std::vector<Eigen::VectorXd> asked_;    // per level: target (equality) or lower bound (inequality)
  int levels_ = 0;
  Eigen::VectorXd inertia_;               // 3n diagonal
  Eigen::VectorXd external_acceleration_; // M^-1 F_ext
  Eigen::VectorXd wrench_world_;
  // The wheels' torque limits as the highest inequality level, rows in qddot: 6 a robot, its block only.
  Eigen::MatrixXd limit_J_;
  Eigen::VectorXd limit_drift_, limit_bound_;
  Eigen::Matrix3d wheel_from_wrench_;  // tau_phi = W tau_B
};

}  // namespace caging
