#include "caging/control/controller.h"

#include <algorithm>
#include <cmath>


namespace caging {

namespace {

// The most rows of one equality or inequality level (identity levels are solved without rows), and the most
// inequality rows of one stack together.
int MaxLevelRows(int robots, const std::vector<const TaskStack*>& stacks, const TaskContext& context) {
  int rows = 0;
  for (const TaskStack* stack : stacks) {
    for (const auto& task : *stack) {
      if (!task->identity_jacobian()) rows = std::max(rows, task->MaxRows(robots, context));
    }
  }
  return rows;
}

int MaxInequalityRows(int robots, const std::vector<const TaskStack*>& stacks, const TaskContext& context) {
  int rows = 0;
  for (const TaskStack* stack : stacks) {
    int in_phase = 0;
    for (const auto& task : *stack) {
      if (task->kind() == Task::Kind::kInequality) in_phase += task->MaxRows(robots, context);
    }
    rows = std::max(rows, in_phase);
  }
  return rows;
}

}  // namespace

double PhaseErrorShare(const Task& task, const TaskRows& rows) {
  if (!task.in_phase_error()) return 0;
  const int m = rows.count;
  if (task.kind() == Task::Kind::kInequality) return rows.e.head(m).cwiseMin(0.0).squaredNorm();
  return rows.e.head(m).squaredNorm();
}

double EvaluateLevels(const TaskStack& stack, const TeamState& state, const TaskContext& context,
                      double min_activation, const Eigen::VectorXd& external_acceleration, std::vector<TaskRows>* rows,
                      std::vector<Eigen::VectorXd>* edot, std::vector<Eigen::VectorXd>* drift) {
  double error_sq = 0;
  for (size_t l = 0; l < stack.size(); ++l) {
    const Task& task = *stack[l];
    TaskRows& level = (*rows)[l];
    task.Evaluate(state, context, min_activation, &level);
    const int m = level.count;
    (*edot)[l].head(m).noalias() = level.J.topRows(m) * state.qdot;
    (*drift)[l].head(m).noalias() = level.Jdot.topRows(m) * state.qdot;
    (*drift)[l].head(m).noalias() += level.J.topRows(m) * external_acceleration;
    error_sq += PhaseErrorShare(task, level);
  }
  return error_sq;
}

void FillControlOutput(const RobotinoModel& model, const TeamState& state, const Eigen::VectorXd& wrench_world,
                       double error_sq, int rank, ControlOutput* out) {
  const int n = state.robots();
  out->wrench_body.resize(3 * n);
  out->wheel_torques.resize(3 * n);
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d tau_B = Rotation(state.heading(i)).transpose() * wrench_world.segment<3>(3 * i);
    out->wrench_body.segment<3>(3 * i) = tau_B;
    out->wheel_torques.segment<3>(3 * i) = model.ScaleWheelTorques(model.WheelTorquesFromWrench(tau_B));
  }
  out->phase_error_norm = std::sqrt(error_sq);
  out->rank = rank;
}

TaskStackController::TaskStackController(const RobotinoModel& model, int robots, HierarchyParams params,
                                         const std::vector<const TaskStack*>& stacks,
                                         const TaskContext& context_for_sizes)
    : model_(model),
      robots_(robots),
      hierarchy_(3 * robots, std::max(kLimitRowsPerRobot * robots, MaxLevelRows(robots, stacks, context_for_sizes)),
                 kLimitRowsPerRobot * robots + MaxInequalityRows(robots, stacks, context_for_sizes), params) {
  const int dof = 3 * robots;
  int max_levels = 0;
  for (const TaskStack* stack : stacks) max_levels = std::max<int>(max_levels, stack->size());
  std::vector<int> max_rows(max_levels, 0);
  for (const TaskStack* stack : stacks) {
    for (size_t l = 0; l < stack->size(); ++l) {
      max_rows[l] = std::max(max_rows[l], (*stack)[l]->MaxRows(robots, context_for_sizes));
    }
  }
  rows_.resize(max_levels);
  drift_.resize(max_levels);
  edot_.resize(max_levels);
  free_.resize(max_levels);
  asked_.resize(max_levels);
  for (int l = 0; l < max_levels; ++l) {
    rows_[l].Reserve(max_rows[l], dof);
    drift_[l].setZero(max_rows[l]);
    edot_[l].setZero(max_rows[l]);
    free_[l].setZero(max_rows[l]);
    asked_[l].setZero(max_rows[l]);
  }
  inertia_.resize(dof);
  for (int i = 0; i < robots; ++i) inertia_.segment<3>(3 * i) = model.inertia();
  external_acceleration_.setZero(dof);
  wrench_world_.setZero(dof);
  limit_J_.setZero(kLimitRowsPerRobot * robots, dof);
  limit_drift_.setZero(kLimitRowsPerRobot * robots);
  limit_bound_.setConstant(kLimitRowsPerRobot * robots, -model.params().max_wheel_torque_nm);
  for (int k = 0; k < 3; ++k) wheel_from_wrench_.col(k) = model.WheelTorquesFromWrench(Eigen::Vector3d::Unit(k));
}

void TaskStackController::LoadWheelLimits(const TeamState& state) {
  // Wheel torques tau_phi = W tau_B = W R^T F_i = W R^T M_i qddot_i; each asks -limit <= tau_phi_w <= limit.
  for (int i = 0; i < robots_; ++i) {
    const Eigen::Matrix3d G =
        wheel_from_wrench_ * Rotation(state.heading(i)).transpose() * inertia_.segment<3>(3 * i).asDiagonal();
    limit_J_.block<3, 3>(kLimitRowsPerRobot * i, 3 * i) = G;
    limit_J_.block<3, 3>(kLimitRowsPerRobot * i + 3, 3 * i) = -G;
  }
}

void TaskStackController::AddLevels(const TaskStack& stack, bool with_inequalities) {
  for (int l = 0; l < levels_; ++l) {
    const Task& task = *stack[l];
    const TaskRows& rows = rows_[l];
    const int m = rows.count;
    Eigen::VectorXd& asked = asked_[l];
    if (task.kind() == Task::Kind::kInequality) {
      if (!with_inequalities) continue;
      // Lower bound b = f u + (1 - f) min(free, u): the plain bound u where the equality levels alone keep it, a
      // blend that fades in with the activation where they would not.
      for (int r = 0; r < m; ++r) {
        const double u = task.gains().Reference(rows.e(r), edot_[l](r));
        const double f = rows.activation(r);
        asked(r) = f * u + (1.0 - f) * std::min(free_[l](r), u);
      }
      hierarchy_.AddInequalityLevel(rows.J.topRows(m), drift_[l].head(m), asked.head(m));
      continue;
    }
    for (int r = 0; r < m; ++r) asked(r) = task.gains().Reference(rows.e(r), edot_[l](r));
    if (task.identity_jacobian()) {
      hierarchy_.AddIdentityLevel(asked.head(m), drift_[l].head(m));
    } else {
      hierarchy_.AddEqualityLevel(rows.J.topRows(m), drift_[l].head(m), asked.head(m));
    }
  }
}

void TaskStackController::Compute(const TaskStack& stack, const TeamState& state, const TaskContext& context,
                                  const Eigen::VectorXd& external_force, bool feed_forward, ControlOutput* out) {
  levels_ = static_cast<int>(stack.size());
  if (feed_forward) {
    external_acceleration_ = external_force.cwiseQuotient(inertia_);
  } else {
    external_acceleration_.setZero();
  }
  const double error_sq = EvaluateLevels(stack, state, context, hierarchy_.params().min_activation,
                                         external_acceleration_, &rows_, &edot_, &drift_);

  // Pass 1: the equality levels alone, and what they would do to each inequality row.
  hierarchy_.Start(inertia_);
  AddLevels(stack, false);
  for (int l = 0; l < levels_; ++l) {
    if (stack[l]->kind() != Task::Kind::kInequality) continue;
    for (int r = 0; r < rows_[l].count; ++r) free_[l](r) = hierarchy_.Predict(rows_[l].J.row(r), drift_[l](r));
  }
  // Pass 2: the wheels' limits above the whole stack.
  hierarchy_.Start(inertia_);
  LoadWheelLimits(state);
  hierarchy_.AddInequalityLevel(limit_J_, limit_drift_, limit_bound_);
  AddLevels(stack, true);
  hierarchy_.Wrench(&wrench_world_);
  FillControlOutput(model_, state, wrench_world_, error_sq, hierarchy_.rank(), out);
}

}  // namespace caging
