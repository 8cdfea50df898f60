#include "two_pass_baseline.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "caging/decision/agents.h"

namespace caging::baseline {

PriorityCascade::PriorityCascade(int dof, int max_inequality_rows, HierarchyParams params)
    : params_(params),
      sqrt_inertia_(Eigen::VectorXd::Ones(std::max(dof, 1))),
      inv_sqrt_inertia_(Eigen::VectorXd::Ones(std::max(dof, 1))),
      z_(Eigen::VectorXd::Zero(std::max(dof, 1))),
      basis_(Eigen::MatrixXd::Zero(std::max(dof, 1), std::max(dof, 1))),
      a_(Eigen::VectorXd::Zero(std::max(dof, 1))),
      coefficients_(Eigen::VectorXd::Zero(std::max(dof, 1))),
      projected_(Eigen::MatrixXd::Zero(std::max(dof, 1), std::max(max_inequality_rows, 1))),
      multiplier_(Eigen::VectorXd::Zero(std::max(max_inequality_rows, 1))),
      residual_(Eigen::VectorXd::Zero(std::max(max_inequality_rows, 1))),
      norm_sq_(Eigen::VectorXd::Zero(std::max(max_inequality_rows, 1))),
      row_norm_sq_(Eigen::VectorXd::Zero(std::max(max_inequality_rows, 1))),
      step_(Eigen::VectorXd::Zero(std::max(dof, 1))),
      gram_(Eigen::MatrixXd::Zero(std::max(max_inequality_rows, 1), std::max(max_inequality_rows, 1))),
      chol_(Eigen::MatrixXd::Zero(std::max(max_inequality_rows, 1), std::max(max_inequality_rows, 1))),
      gradient_(Eigen::VectorXd::Zero(std::max(max_inequality_rows, 1))),
      candidate_(Eigen::VectorXd::Zero(std::max(max_inequality_rows, 1))),
      active_(Eigen::VectorXi::Zero(std::max(max_inequality_rows, 1))),
      in_active_(Eigen::VectorXi::Zero(std::max(max_inequality_rows, 1))),
      has_column_(Eigen::VectorXi::Zero(std::max(max_inequality_rows, 1))) {
  if (dof <= 0) throw std::invalid_argument("PriorityCascade: dof must be positive, got " + std::to_string(dof));
  if (max_inequality_rows < 0) throw std::invalid_argument("PriorityCascade: max_inequality_rows must be >= 0");
  if (!(params.rank_tolerance > 0) || !(params.damping >= 0)) {
    throw std::invalid_argument("PriorityCascade: rank_tolerance must be positive and damping non-negative");
  }
}

void PriorityCascade::Start(const Eigen::VectorXd& inertia) {
  if (inertia.size() != z_.size() || !(inertia.array() > 0).all()) {
    throw std::invalid_argument("PriorityCascade::Start: inertia needs " + std::to_string(z_.size()) +
                                " positive entries, got " + std::to_string(inertia.size()));
  }
  sqrt_inertia_ = inertia.cwiseSqrt();
  inv_sqrt_inertia_ = sqrt_inertia_.cwiseInverse();
  z_.setZero();
  rank_ = 0;
  exhausted_ = false;
}

bool PriorityCascade::ProjectOffBasis() {
  // The second pass removes what round-off left of the basis directions.
  for (int pass = 0; pass < 2 && rank_ > 0; ++pass) {
    coefficients_.head(rank_).noalias() = basis_.leftCols(rank_).transpose() * a_;
    a_.noalias() -= basis_.leftCols(rank_) * coefficients_.head(rank_);
  }
  return a_.squaredNorm() > 0;
}

void PriorityCascade::TakeDirection() { basis_.col(rank_++) = a_ / a_.norm(); }

bool PriorityCascade::AddRow(const JacobianRow& J_row, double drift, double target_eddot) {
  if (exhausted_) return false;
  a_ = J_row.transpose().cwiseProduct(inv_sqrt_inertia_);
  const double row_norm_sq = a_.squaredNorm();
  if (!(row_norm_sq > 0)) return false;
  const double residual = target_eddot - drift - a_.dot(z_);
  ProjectOffBasis();
  const double projected_sq = a_.squaredNorm();
  const double relative_sq = projected_sq / row_norm_sq;
  if (relative_sq < params_.rank_tolerance * params_.rank_tolerance || rank_ == dof()) return false;
  // Damping only where the row is close to dependent: gain = min(1, s^2 / damping^2), s = |a_proj| / |a|. The step
  // is then at most |residual| / (damping |a|), and a well-conditioned row gets exactly its target.
  const double gain = relative_sq / (relative_sq + params_.damping * params_.damping);
  // a . (a_proj t) = |a_proj|^2 t: the step meets the residual (times the damping gain) along a_proj only.
  z_ += a_ * (gain * residual / projected_sq);
  TakeDirection();
  return true;
}

int PriorityCascade::AddInequalityLevel(const Eigen::Ref<const Eigen::MatrixXd>& J,
                                        const Eigen::Ref<const Eigen::VectorXd>& drift,
                                        const Eigen::Ref<const Eigen::VectorXd>& lower_bound,
                                        const Eigen::Ref<const Eigen::VectorXi>& lock) {
  const int m = static_cast<int>(J.rows());
  if (m > projected_.cols()) {
    throw std::invalid_argument("PriorityCascade::AddInequalityLevel: " + std::to_string(m) + " rows, capacity " +
                                std::to_string(projected_.cols()));
  }
  if (exhausted_ || m == 0) return 0;
  const double tol_sq = params_.rank_tolerance * params_.rank_tolerance;
  // Regularisation of the dual: it makes rows that conflict share the shortfall (and keeps the dual's matrix
  // positive definite); a feasible row at its bound falls short by about reg times its residual.
  // The floor keeps it positive definite with no damping at all.
  const double reg = 1e-4 * params_.damping * params_.damping + 1e-12;
  double scale = 0;
  for (int j = 0; j < m; ++j) {
    a_ = J.row(j).transpose().cwiseProduct(inv_sqrt_inertia_);
    row_norm_sq_(j) = a_.squaredNorm();
    residual_(j) = lower_bound(j) - drift(j) - a_.dot(z_);  // need projected_j . step >= residual_j
    ProjectOffBasis();
    projected_.col(j) = a_;
    norm_sq_(j) = a_.squaredNorm();
    multiplier_(j) = 0;
    scale = std::max(scale, std::abs(residual_(j)));
  }
  SolveDual(m, tol_sq, reg, 1e-12 * (1.0 + scale));
  step_.noalias() = projected_.leftCols(m) * multiplier_.head(m);
  z_ += step_;
  int at_bound = 0;
  for (int j = 0; j < m; ++j) {
    const bool active = multiplier_(j) > 0;
    at_bound += active ? 1 : 0;
    if (!(active || lock(j)) || rank_ == dof()) continue;
    a_ = projected_.col(j);
    ProjectOffBasis();  // against the directions this level has already taken
    if (a_.squaredNorm() > tol_sq * row_norm_sq_(j)) TakeDirection();
  }
  return at_bound;
}

// Minimises 1/2 l^T H l - l^T r over l >= 0 (H = P^T P + reg diag(|a_j|^2), P the projected rows, r = residual_),
// exactly, by the active-set method of Lawson and Hanson: add the row whose bound is most violated to the active
// set, solve the active rows as equalities (Cholesky of H restricted to them), and step back to the feasible
// boundary whenever a multiplier would turn negative. H is positive definite, so it ends after finitely many
// changes of the set; the cap only guards against round-off cycling.
//
// Only rows in the set have non-zero multipliers, so only their columns of H are ever needed: each is computed
// (into gram_) when its row first enters. In the benchmark's twelve-robot manipulation step a level has 39 rows on
// average, and 6 of them end in the set after 8.5 changes. The whole of H cost O(m^2 dof), and the gradient over
// every row O(m^2) a change; this costs O(m dof) a row that enters and O(m k) a change with k rows in the set.
void PriorityCascade::SolveDual(int m, double tol_sq, double reg, double tolerance) {
  const int max_changes = 3 * m + 10;
  active_count_ = 0;
  factored_count_ = 0;
  for (int j = 0; j < m; ++j) in_active_(j) = 0;
  for (int j = 0; j < m; ++j) has_column_(j) = 0;
  for (int change = 0; change < max_changes; ++change) {
    // Negative gradient w = r - H l, from the set's columns; the most violated row outside the set enters it.
    gradient_.head(m) = residual_.head(m);
    for (int k = 0; k < active_count_; ++k) {
      const int j = active_(k);
      gradient_.head(m).noalias() -= gram_.col(j).head(m) * multiplier_(j);
    }
    int entering = -1;
    double most = tolerance;
    for (int j = 0; j < m; ++j) {
      if (in_active_(j) || norm_sq_(j) <= tol_sq * row_norm_sq_(j)) continue;
      if (gradient_(j) > most) {
        most = gradient_(j);
        entering = j;
      }
    }
    if (entering < 0) return;
    if (!has_column_(entering)) {
      gram_.col(entering).head(m).noalias() = projected_.leftCols(m).transpose() * projected_.col(entering);
      gram_(entering, entering) += reg * row_norm_sq_(entering);
      has_column_(entering) = 1;
    }
    in_active_(entering) = 1;
    active_(active_count_++) = entering;
    for (;;) {
      SolveActive();  // candidate_ on the active rows
      double alpha = 1.0;
      int blocking = -1;  // the row whose multiplier reaches zero first
      for (int k = 0; k < active_count_; ++k) {
        const int j = active_(k);
        if (candidate_(k) > 0) continue;
        const double ratio = multiplier_(j) / (multiplier_(j) - candidate_(k));
        if (ratio < alpha) {
          alpha = ratio;
          blocking = j;
        }
      }
      for (int k = 0; k < active_count_; ++k) {
        const int j = active_(k);
        multiplier_(j) += alpha * (candidate_(k) - multiplier_(j));
      }
      if (blocking < 0) break;
      // Exactly zero: in round-off the step can leave it a hair above, and the row would never leave the set
      // (the loop would step by nothing for ever). One row leaves per pass, so the pass count is bounded.
      multiplier_(blocking) = 0;
      // Rows whose multiplier reached zero leave the set.
      int kept = 0;
      for (int k = 0; k < active_count_; ++k) {
        const int j = active_(k);
        if (multiplier_(j) > 0) {
          active_(kept++) = j;
        } else {
          multiplier_(j) = 0;
          in_active_(j) = 0;
          factored_count_ = std::min(factored_count_, kept);  // the factor's rows from here on are stale
        }
      }
      active_count_ = kept;
      if (active_count_ == 0) break;
    }
  }
}

// candidate_ = H_AA^{-1} r_A by Cholesky of the active block into chol_ (in place, no allocation). Row a of the
// factor depends only on rows before it, so only the rows after the last change are computed: appending a row to
// the set costs O(k^2), not O(k^3). H_AA is read from the set's columns of gram_ (b <= a: column active_(b)).
void PriorityCascade::SolveActive() {
  const int k = active_count_;
  for (int a = factored_count_; a < k; ++a) {
    for (int b = 0; b <= a; ++b) {
      double sum = gram_(active_(a), active_(b));
      for (int c = 0; c < b; ++c) sum -= chol_(a, c) * chol_(b, c);
      if (a == b) {
        chol_(a, a) = std::sqrt(std::max(sum, std::numeric_limits<double>::min()));
      } else {
        chol_(a, b) = sum / chol_(b, b);
      }
    }
  }
  factored_count_ = k;
  for (int a = 0; a < k; ++a) {  // forward: L y = r_A
    double sum = residual_(active_(a));
    for (int c = 0; c < a; ++c) sum -= chol_(a, c) * candidate_(c);
    candidate_(a) = sum / chol_(a, a);
  }
  for (int a = k - 1; a >= 0; --a) {  // back: L^T x = y
    double sum = candidate_(a);
    for (int c = a + 1; c < k; ++c) sum -= chol_(c, a) * candidate_(c);
    candidate_(a) = sum / chol_(a, a);
  }
}

void PriorityCascade::AddIdentityLevel(const Eigen::Ref<const Eigen::VectorXd>& target_eddot,
                                       const Eigen::Ref<const Eigen::VectorXd>& drift) {
  if (exhausted_) return;
  // In z coordinates the target is z* = M^{1/2} (target - drift); the closest point of z + null(B) is reached by
  // the step (I - B B^T)(z* - z).
  a_ = sqrt_inertia_.cwiseProduct(target_eddot - drift) - z_;
  ProjectOffBasis();
  z_ += a_;
  rank_ = dof();
  exhausted_ = true;
}

double PriorityCascade::Predict(const JacobianRow& J_row, double drift) const {
  return J_row.dot(inv_sqrt_inertia_.cwiseProduct(z_).transpose()) + drift;
}

void PriorityCascade::Wrench(Eigen::VectorXd* F) const { *F = sqrt_inertia_.cwiseProduct(z_); }

void PriorityCascade::Acceleration(Eigen::VectorXd* qddot) const { *qddot = inv_sqrt_inertia_.cwiseProduct(z_); }

namespace {

int MaxInequalityRows(int robots, const std::vector<const TaskStack*>& stacks, const TaskContext& context) {
  int rows = 0;
  for (const TaskStack* stack : stacks) {
    for (const auto& task : *stack) {
      if (task->kind() == Task::Kind::kInequality) rows = std::max(rows, task->MaxRows(robots, context));
    }
  }
  return rows;
}

}  // namespace

TwoPassController::TwoPassController(const RobotinoModel& model, int robots, HierarchyParams params,
                                         const std::vector<const TaskStack*>& stacks,
                                         const TaskContext& context_for_sizes)
    : model_(model),
      robots_(robots),
      cascade_(3 * robots, MaxInequalityRows(robots, stacks, context_for_sizes), params) {
  const int dof = 3 * robots;
  int max_levels = 0;
  for (const TaskStack* stack : stacks) max_levels = std::max<int>(max_levels, stack->size());
  std::vector<int> max_rows(max_levels, 0);
  int widest = 0;
  for (const TaskStack* stack : stacks) {
    for (size_t l = 0; l < stack->size(); ++l) {
      max_rows[l] = std::max(max_rows[l], (*stack)[l]->MaxRows(robots, context_for_sizes));
      widest = std::max(widest, max_rows[l]);
    }
  }
  bound_.setZero(widest);
  lock_.setZero(widest);
  rows_.resize(max_levels);
  drift_.resize(max_levels);
  edot_.resize(max_levels);
  free_.resize(max_levels);
  asked_.resize(max_levels);
  for (int l = 0; l < max_levels; ++l) {
    asked_[l].setZero(max_rows[l]);
    rows_[l].Reserve(max_rows[l], dof);
    drift_[l].setZero(max_rows[l]);
    edot_[l].setZero(max_rows[l]);
    free_[l].setZero(max_rows[l]);
  }
  inertia_.resize(dof);
  for (int i = 0; i < robots; ++i) inertia_.segment<3>(3 * i) = model.inertia();
  external_acceleration_.setZero(dof);
  wrench_world_.setZero(dof);
  identity_target_.setZero(std::max(dof, widest));
}

void TwoPassController::AddLevels(const TaskStack& stack, bool with_inequalities) {
  for (int l = 0; l < levels_; ++l) {
    const Task& task = *stack[l];
    const TaskRows& rows = rows_[l];
    const int m = rows.count;
    if (task.kind() == Task::Kind::kInequality) {
      if (!with_inequalities) continue;
      // Lower bound b = f u + (1 - f) min(free, u): the plain bound u where the free solution keeps it, a blend
      // that fades in with the activation where it would not; those rows are locked at what they get.
      for (int r = 0; r < m; ++r) {
        const double u = task.gains().Reference(rows.e(r), edot_[l](r));
        const double free = free_[l](r);
        const double f = rows.activation(r);
        bound_(r) = f * u + (1.0 - f) * std::min(free, u);
        asked_[l](r) = bound_(r);
        lock_(r) = free < u ? 1 : 0;
      }
      cascade_.AddInequalityLevel(rows.J.topRows(m), drift_[l].head(m), bound_.head(m), lock_.head(m));
    } else if (task.identity_jacobian()) {
      for (int r = 0; r < m; ++r) identity_target_(r) = task.gains().Reference(rows.e(r), edot_[l](r));
      asked_[l].head(m) = identity_target_.head(m);
      cascade_.AddIdentityLevel(identity_target_.head(m), drift_[l].head(m));
    } else {
      for (int r = 0; r < m; ++r) {
        asked_[l](r) = task.gains().Reference(rows.e(r), edot_[l](r));
        cascade_.AddRow(rows.J.row(r), drift_[l](r), asked_[l](r));
      }
    }
  }
}

void TwoPassController::Compute(const TaskStack& stack, const TeamState& state, const TaskContext& context,
                                const Eigen::VectorXd& external_force, bool feed_forward, ControlOutput* out) {
  levels_ = static_cast<int>(stack.size());
  if (feed_forward) {
    external_acceleration_ = external_force.cwiseQuotient(inertia_);
  } else {
    external_acceleration_.setZero();
  }
  const double error_sq = EvaluateLevels(stack, state, context, cascade_.params().min_activation,
                                         external_acceleration_, &rows_, &edot_, &drift_);

  // Pass 1: the equality levels alone, and what they would do to each inequality row.
  cascade_.Start(inertia_);
  AddLevels(stack, false);
  for (int l = 0; l < levels_; ++l) {
    if (stack[l]->kind() != Task::Kind::kInequality) continue;
    for (int r = 0; r < rows_[l].count; ++r) free_[l](r) = cascade_.Predict(rows_[l].J.row(r), drift_[l](r));
  }
  // Pass 2: the whole stack.
  cascade_.Start(inertia_);
  AddLevels(stack, true);
  cascade_.Wrench(&wrench_world_);
  FillControlOutput(model_, state, wrench_world_, error_sq, cascade_.rank(), out);
}

}  // namespace caging::baseline
