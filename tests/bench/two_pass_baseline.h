// The task hierarchy as it was before the hierarchical QP, kept for the benchmark only (caging-bench runs it
// beside TaskStackController in the same process): a projection cascade of equality rows with a small QP per
// inequality level, and a controller that solves the equality levels alone first and then the whole stack with
// the rows the first pass would violate locked. It does not keep every inequality row above its bound against
// the levels below it (docs/mathematics.md, section 5); nothing in the product uses it.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "caging/control/controller.h"
#include "caging/control/hierarchy.h"
#include "caging/control/tasks.h"
#include "caging/model/robot_model.h"
#include "caging/model/team_state.h"

namespace caging::baseline {

class PriorityCascade {
 public:
  // max_inequality_rows: the most rows one inequality level may have.
  PriorityCascade(int dof, int max_inequality_rows, HierarchyParams params);

  int dof() const { return static_cast<int>(z_.size()); }
  const HierarchyParams& params() const { return params_; }

  // Begins a solve for the given inertia diagonal (length dof, positive). Clears the solution and the basis.
  void Start(const Eigen::VectorXd& inertia);
  // Adds a row (1 x dof, world-frame task Jacobian row) at a priority below all rows added since Start, asking for
  // the task acceleration target_eddot. Returns false if the row was dropped as dependent on higher rows.
  bool AddRow(const JacobianRow& J_row, double drift, double target_eddot);
  // An inequality level: rows J (m x dof), eddot_j = J_j qddot + drift_j >= lower_bound_j. Rows with lock(j) set
  // take their directions whether or not they end at their bound. Returns the number of rows at their bound.
  int AddInequalityLevel(const Eigen::Ref<const Eigen::MatrixXd>& J, const Eigen::Ref<const Eigen::VectorXd>& drift,
                         const Eigen::Ref<const Eigen::VectorXd>& lower_bound,
                         const Eigen::Ref<const Eigen::VectorXi>& lock);
  // A level with J = I on every coordinate: asks qddot = target - drift as closely as the free directions allow.
  void AddIdentityLevel(const Eigen::Ref<const Eigen::VectorXd>& target_eddot,
                        const Eigen::Ref<const Eigen::VectorXd>& drift);
  // The task acceleration the current solution gives a row: J M^{-1} F + drift.
  double Predict(const JacobianRow& J_row, double drift) const;

  // Directions taken so far (the rank of the stack).
  int rank() const { return rank_; }
  // The world-frame wrench F = M^{1/2} z and the acceleration M^{-1} F it produces.
  void Wrench(Eigen::VectorXd* F) const;
  void Acceleration(Eigen::VectorXd* qddot) const;

 private:
  HierarchyParams params_;
  Eigen::VectorXd sqrt_inertia_;
  Eigen::VectorXd inv_sqrt_inertia_;
  Eigen::VectorXd z_;
  Eigen::MatrixXd basis_;  // dof x dof, first rank_ columns used
  int rank_ = 0;
  bool exhausted_ = false;  // an identity level took every direction
  // Workspace.
  bool ProjectOffBasis();  // a_ -= B B^T a_ (twice); returns false if nothing of it is left
  void TakeDirection();    // appends a_ (projected) to B
  void SolveDual(int m, double tol_sq, double reg, double tolerance);
  void SolveActive();
  Eigen::VectorXd a_;
  Eigen::VectorXd coefficients_;
  Eigen::MatrixXd projected_;  // dof x max_inequality_rows: the level's rows in the free directions
  Eigen::VectorXd multiplier_, residual_, norm_sq_, row_norm_sq_, step_;
  Eigen::MatrixXd gram_, chol_;  // the dual's matrix (the columns of rows that entered) and its active block's factor
  Eigen::VectorXd gradient_;     // the dual's negative gradient r - H l
  Eigen::VectorXd candidate_;
  Eigen::VectorXi active_, in_active_, has_column_;
  int active_count_ = 0;
  int factored_count_ = 0;  // leading active rows whose Cholesky rows are current
};


class TwoPassController {
 public:
  // Reserves the workspace for every stack it will be given so that no step allocates.
  TwoPassController(const RobotinoModel& model, int robots, HierarchyParams params,
                      const std::vector<const TaskStack*>& stacks, const TaskContext& context_for_sizes);
  // It refers to the model it was built with: neither copied nor moved.
  TwoPassController(const TwoPassController&) = delete;
  TwoPassController& operator=(const TwoPassController&) = delete;

  // external_force: the world-frame contact force on each robot (3n), used only if feed_forward is set.
  void Compute(const TaskStack& stack, const TeamState& state, const TaskContext& context,
               const Eigen::VectorXd& external_force, bool feed_forward, ControlOutput* out);

  // The rows of the last Compute, level by level (for logs and tests).
  const TaskRows& rows(int level) const { return rows_[level]; }
  const Eigen::VectorXd& drift(int level) const { return drift_[level]; }
  // What the cascade was asked of each row in the last Compute's second pass: a target, or a lower bound.
  const Eigen::VectorXd& asked(int level) const { return asked_[level]; }
  int levels() const { return levels_; }

 private:
  void AddLevels(const TaskStack& stack, bool with_inequalities);

  const RobotinoModel& model_;
  int robots_;
  PriorityCascade cascade_;
  std::vector<TaskRows> rows_;            // per level
  std::vector<Eigen::VectorXd> drift_;    // per level: Jdot qdot + J M^-1 F_ext
  std::vector<Eigen::VectorXd> edot_;     // per level: J qdot
  std::vector<Eigen::VectorXd> free_;     // per level: pass-1 acceleration of inequality rows
  std::vector<Eigen::VectorXd> asked_;    // per level: target or lower bound
  int levels_ = 0;
  Eigen::VectorXd inertia_;               // 3n diagonal
  Eigen::VectorXd external_acceleration_; // M^-1 F_ext
  Eigen::VectorXd wrench_world_;
  Eigen::VectorXd identity_target_;       // 3n
  Eigen::VectorXd bound_;                 // an inequality level's lower bounds
  Eigen::VectorXi lock_;                  // and which of its rows take their directions regardless
};

}  // namespace caging::baseline
