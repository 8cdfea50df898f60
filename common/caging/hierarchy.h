// The strict-priority cascade of paper Section 5 (eqs. 26-30), dynamically consistent.
//
// With the team's inertia M (diagonal, see robot_model.h) and the world-frame wrench F, a row of a task satisfies
// eddot = J M^{-1} F + drift. The paper's weighted inverse Q^{#M} = J^T (J M^{-1} J^T)^{-1} makes every level the
// M^{-1}-norm-minimal F that meets it; in the coordinates z = M^{-1/2} F this is the ordinary minimum-norm solution
// of rows a = J M^{-1/2}. The cascade keeps an orthonormal basis B of the directions of z that higher-priority rows
// have taken (its complement is the paper's null-space projector N_i). Each new row is projected off B
// (Gram-Schmidt, twice for round-off), its residual is met along the projected direction only, and the direction
// joins B. A row added later can therefore never change what an earlier row gets: priorities do not interfere.
//
// Rank loss: a row whose projected norm falls below rank_tolerance times its own norm depends on higher rows and is
// dropped; otherwise the step along it is damped, gain s^2 / (s^2 + damping^2) with s the relative projected norm,
// so the wrench stays bounded (|step| <= |residual| / (2 damping |row|)) however close to singular a level comes.
// A well-conditioned row (s = 1) gets 1 / (1 + damping^2) of its target (99 % at damping 0.1); the PD loops
// absorb that as a slightly lower gain. Damping never leaks into higher rows.
//
// Inequality levels (AddInequalityLevel) ask eddot_j >= b_j of their rows: the smallest step in the free directions
// that meets every bound solves a small QP, solved exactly through its dual (a non-negative least-squares problem,
// by an active-set method), regularised so that dependent or conflicting rows share the shortfall instead of one
// being dropped.
// The rows that end at their bound, and those the caller marks, then take their directions: lower levels cannot
// change their accelerations.
//
// Equality rows added one by one form levels by the caller's convention; within a level, rows that conflict are
// resolved in the order they are added. A level whose Jacobian is the identity (every coordinate, as the damping
// and the individual regulation) may ask for more than the directions left; AddIdentityLevel solves it as a least
// squares problem in the kinetic metric: the closest acceleration to the target, |M^{1/2}(qddot - target)|, that
// leaves every higher row as it was. It takes every remaining direction. Real-time safe: no allocation after
// construction.
#pragma once

#include <Eigen/Core>

namespace caging {

struct HierarchyParams {
  double rank_tolerance = 1e-6;
  double damping = 0.1;
  double min_activation = 0.01;
};

// A row of a task Jacobian as stored in a column-major matrix (inner stride = rows).
using JacobianRow = Eigen::Ref<const Eigen::RowVectorXd, 0, Eigen::InnerStride<>>;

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

}  // namespace caging
