#include "caging/hierarchy.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace caging {

namespace {
// Projected Gauss-Seidel stops when no multiplier moves the solution by more than this (relative), or after
// kMaxSweeps sweeps; both are fixed, so the result is deterministic.
constexpr int kMaxSweeps = 200;
constexpr double kSweepTolerance = 1e-12;
}  // namespace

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
      step_(Eigen::VectorXd::Zero(std::max(dof, 1))) {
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
  // Regularisation of the dual: bounds the multipliers where rows conflict or depend on each other, at the price of
  // a small shortfall on rows at their bound.
  const double reg = params_.damping * params_.damping;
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
  // Projected Gauss-Seidel on the dual: step = sum_j multiplier_j projected_j, multiplier_j >= 0.
  step_.setZero();
  for (int sweep = 0; sweep < kMaxSweeps; ++sweep) {
    double largest_move = 0;
    for (int j = 0; j < m; ++j) {
      if (norm_sq_(j) <= tol_sq * row_norm_sq_(j)) continue;  // fixed by higher levels: nothing to move
      const double shortfall = residual_(j) - projected_.col(j).dot(step_);
      const double updated =
          std::max(0.0, multiplier_(j) + shortfall / (norm_sq_(j) + reg * row_norm_sq_(j)));
      const double change = updated - multiplier_(j);
      if (change != 0) {
        step_ += change * projected_.col(j);
        multiplier_(j) = updated;
        largest_move = std::max(largest_move, std::abs(change) * std::sqrt(norm_sq_(j)));
      }
    }
    if (largest_move <= kSweepTolerance * (1.0 + scale)) break;
  }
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

}  // namespace caging
