#include "caging/control/hierarchy.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace caging {

namespace {

// A constraint blocks a step only if the step decreases it by more than this, relative to |c| |y|; a constraint
// enters the face only if this much of it is left off the face. The two agree, so a constraint that blocks can
// always enter; one nearly dependent on the face changes by less than this along any step in it.
constexpr double kDependent = 1e-10;
// A row of an inequality level left short by more than this (relative to 1 + |target|) is locked at what it got.
constexpr double kShort = 1e-10;

int AtLeastOne(int n) { return std::max(n, 1); }

}  // namespace

HierarchicalQp::HierarchicalQp(int dof, int max_level_rows, int max_inequality_rows, HierarchyParams params)
    : params_(params) {
  if (dof <= 0) throw std::invalid_argument("HierarchicalQp: dof must be positive, got " + std::to_string(dof));
  if (max_level_rows < 0 || max_inequality_rows < 0) {
    throw std::invalid_argument("HierarchicalQp: row capacities must be >= 0");
  }
  if (!(params.rank_tolerance > 0 && params.rank_tolerance < 1) || !(params.damping >= 0 && params.damping < 1)) {
    throw std::invalid_argument("HierarchicalQp: rank_tolerance must be in (0, 1) and damping in [0, 1)");
  }
  const int d = dof, L = AtLeastOne(max_level_rows), H = AtLeastOne(max_inequality_rows);
  sqrt_inertia_.setOnes(d);
  inv_sqrt_inertia_.setOnes(d);
  z_.setZero(d);
  locked_.setZero(d, d);
  constraint_.setZero(d, H);
  constraint_bound_.setZero(H);
  constraint_norm_.setZero(H);
  constraint_value_.setZero(H);
  constraint_step_.setZero(H);
  working_.setZero(d);
  in_working_.setZero(H);
  skip_.setZero(H);
  face_.setZero(d, d);
  face_r_.setZero(d, d);
  rows_.setZero(d, L);
  target_.setZero(L);
  row_norm_.setZero(L);
  row_value_.setZero(L);
  row_step_.setZero(L);
  identity_target_.setZero(d);
  in_objective_.setZero(L);
  entered_.setZero(L);
  damped_.setZero(L);
  level_start_.setZero(d);
  projected_.setZero(d, L);
  projected_damping_.setZero(d, L);
  damping_dir_.setZero(d, L);  // at most one damping term a row
  damping_weight_.setZero(L);
  ls_dir_.setZero(d, d);
  ls_coef_.setZero(2 * L, d);
  ls_q_.setZero(2 * L, d);
  ls_t_.setZero(d, d);
  ls_rhs_.setZero(2 * L);
  ls_lc_.setZero(2 * L);
  ls_source_.setZero(2 * L);
  ls_last_left_.setZero(d);
  ls_v_.setZero(d);
  x_.setZero(d);
  coef_.setZero(d);
  row_coef_.setZero(L);
  step_.setZero(d);
  gradient_.setZero(d);
  lambda_.setZero(d);
}

void HierarchicalQp::Start(const Eigen::VectorXd& inertia) {
  if (inertia.size() != z_.size() || !(inertia.array() > 0).all() || !inertia.allFinite()) {
    throw std::invalid_argument("HierarchicalQp::Start: inertia needs " + std::to_string(z_.size()) +
                                " positive finite entries, got " + std::to_string(inertia.size()));
  }
  sqrt_inertia_ = inertia.cwiseSqrt();
  inv_sqrt_inertia_ = sqrt_inertia_.cwiseInverse();
  z_.setZero();
  rank_ = 0;
  exhausted_ = false;
  constraints_ = 0;
  last_iterations_ = 0;
  cut_off_levels_ = 0;
}

void HierarchicalQp::ProjectOffLocked(Eigen::Ref<Eigen::VectorXd> x) {
  for (int pass = 0; pass < 2 && rank_ > 0; ++pass) {
    coef_.head(rank_).noalias() = locked_.leftCols(rank_).transpose() * x;
    x.noalias() -= locked_.leftCols(rank_) * coef_.head(rank_);
  }
}

void HierarchicalQp::ProjectOffFace(Eigen::Ref<Eigen::VectorXd> x) {
  const int w = working_count_;
  for (int pass = 0; pass < 2; ++pass) {
    if (rank_ > 0) {
      coef_.head(rank_).noalias() = locked_.leftCols(rank_).transpose() * x;
      x.noalias() -= locked_.leftCols(rank_) * coef_.head(rank_);
    }
    if (w > 0) {
      coef_.head(w).noalias() = face_.leftCols(w).transpose() * x;
      x.noalias() -= face_.leftCols(w) * coef_.head(w);
    }
  }
}

void HierarchicalQp::Lock(const Eigen::Ref<const Eigen::VectorXd>& a) {
  if (rank_ == dof()) return;
  x_ = a;
  ProjectOffLocked(x_);
  const double norm = x_.norm();
  if (norm > params_.rank_tolerance * a.norm()) locked_.col(rank_++) = x_ / norm;
}

void HierarchicalQp::AddConstraint(const Eigen::Ref<const Eigen::VectorXd>& a, double bound) {
  x_ = a;
  ProjectOffLocked(x_);
  const double norm = a.norm();
  if (!(x_.norm() > kDependent * norm)) return;  // the locked directions fix it already
  if (constraints_ == constraint_.cols()) {
    throw std::logic_error("HierarchicalQp: more inequality rows than the capacity of " +
                           std::to_string(constraint_.cols()));
  }
  constraint_.col(constraints_) = a;
  constraint_bound_(constraints_) = bound;
  constraint_norm_(constraints_) = norm;
  ++constraints_;
}

bool HierarchicalQp::AppendFace(int k) {
  const int w = working_count_;
  if (rank_ + w == dof()) return false;
  x_ = constraint_.col(k);
  ProjectOffLocked(x_);
  face_r_.col(w).head(w).setZero();
  for (int pass = 0; pass < 2 && w > 0; ++pass) {
    coef_.head(w).noalias() = face_.leftCols(w).transpose() * x_;
    x_.noalias() -= face_.leftCols(w) * coef_.head(w);
    face_r_.col(w).head(w) += coef_.head(w);
  }
  const double norm = x_.norm();
  if (!(norm > kDependent * constraint_norm_(k))) return false;
  face_.col(w) = x_ / norm;
  face_r_(w, w) = norm;
  working_(w) = k;
  in_working_(k) = 1;
  ++working_count_;
  return true;
}

void HierarchicalQp::RebuildFace() {
  const int kept = working_count_;
  working_count_ = 0;
  for (int p = 0; p < kept; ++p) {
    const int k = working_(p);
    in_working_(k) = 0;
    // A subset of independent constraints is independent: this cannot fail but for round-off.
    if (!AppendFace(k)) skip_(k) = 1;
  }
}

void HierarchicalQp::LoadRows(const Eigen::Ref<const Eigen::MatrixXd>& J,
                              const Eigen::Ref<const Eigen::VectorXd>& drift,
                              const Eigen::Ref<const Eigen::VectorXd>& target) {
  const int m = static_cast<int>(J.rows());
  if (m > rows_.cols() || J.cols() != dof() || drift.size() != m || target.size() != m) {
    throw std::invalid_argument("HierarchicalQp: a level of " + std::to_string(m) + " x " +
                                std::to_string(J.cols()) + " rows for capacity " + std::to_string(rows_.cols()) +
                                " x " + std::to_string(dof()) + ", or drift and target of other lengths");
  }
  for (int j = 0; j < m; ++j) {
    rows_.col(j) = J.row(j).transpose().cwiseProduct(inv_sqrt_inertia_);
    target_(j) = target(j) - drift(j);
    row_norm_(j) = rows_.col(j).norm();
  }
}

void HierarchicalQp::AddEqualityLevel(const Eigen::Ref<const Eigen::MatrixXd>& J,
                                      const Eigen::Ref<const Eigen::VectorXd>& drift,
                                      const Eigen::Ref<const Eigen::VectorXd>& target) {
  LoadRows(J, drift, target);
  if (exhausted_ || J.rows() == 0) return;
  SolveLevel(LevelKind::kEquality, static_cast<int>(J.rows()));
}

int HierarchicalQp::AddInequalityLevel(const Eigen::Ref<const Eigen::MatrixXd>& J,
                                       const Eigen::Ref<const Eigen::VectorXd>& drift,
                                       const Eigen::Ref<const Eigen::VectorXd>& lower_bound) {
  LoadRows(J, drift, lower_bound);
  const int m = static_cast<int>(J.rows());
  if (!exhausted_ && m > 0) SolveLevel(LevelKind::kInequality, m);
  int at_or_below = 0;
  for (int j = 0; j < m; ++j) {
    const double value = rows_.col(j).dot(z_);
    const double shortfall = target_(j) - value;
    if (shortfall >= -kShort * (1 + std::abs(target_(j)))) ++at_or_below;
    if (exhausted_) continue;
    if (shortfall > kShort * (1 + std::abs(target_(j)))) {
      Lock(rows_.col(j));  // short of its bound: any lower solution must keep it exactly there
    } else {
      AddConstraint(rows_.col(j), std::min(target_(j), value));
    }
  }
  return at_or_below;
}

void HierarchicalQp::AddIdentityLevel(const Eigen::Ref<const Eigen::VectorXd>& target,
                                      const Eigen::Ref<const Eigen::VectorXd>& drift) {
  if (target.size() != dof() || drift.size() != dof()) {
    throw std::invalid_argument("HierarchicalQp::AddIdentityLevel: target and drift need " + std::to_string(dof()) +
                                " entries");
  }
  if (exhausted_) return;
  identity_target_ = sqrt_inertia_.cwiseProduct(target - drift);
  SolveLevel(LevelKind::kIdentity, 0);
  rank_ = dof();
  exhausted_ = true;
}

void HierarchicalQp::EnterObjective(int j) {
  in_objective_(j) = 1;
  if (!entered_(j)) {
    entered_(j) = 1;
    projected_.col(j) = rows_.col(j);
    ProjectOffFace(projected_.col(j));
  }
  if (!ls_valid_) return;  // the next face solve builds the objective anew, this row with it
  // Its free part off the face and the objective's rows before it: how close to dependent it is.
  const double left = LsAppend(j);
  const double norm = row_norm_(j);
  if (norm > 0 && !damped_(j)) MaybeDamp(j, left / norm, /*free_part=*/ls_last_left_);
}

// A row with s = |free part| / |a| in (rank_tolerance, damping) gets a damping term along its free part, once a
// level: mu = |a| sqrt(damping^2 - s^2) (hierarchy.h).
void HierarchicalQp::MaybeDamp(int j, double s, const Eigen::Ref<const Eigen::VectorXd>& free_part) {
  const double lambda = params_.damping;
  if (!(s > params_.rank_tolerance && s < lambda) || damping_count_ == damping_dir_.cols()) return;
  const double norm = free_part.norm();
  if (!(norm > 0)) return;
  const int g = damping_count_++;
  damping_dir_.col(g) = free_part / norm;
  damping_weight_(g) = row_norm_(j) * std::sqrt(lambda * lambda - s * s);
  projected_damping_.col(g) = damping_weight_(g) * damping_dir_.col(g);  // free_part is off the face already
  damped_(j) = 1;
  if (ls_valid_) LsAppend(-(g + 1));
}

void HierarchicalQp::ProjectCachedOff(const Eigen::Ref<const Eigen::VectorXd>& q, int m) {
  // The cached rows are orthogonal to the locked directions and the face before q: removing q's component once
  // keeps them projected off the new face.
  if (m > 0) {
    row_coef_.head(m).noalias() = projected_.leftCols(m).transpose() * q;
    projected_.leftCols(m).noalias() -= q * row_coef_.head(m).transpose();
  }
  if (damping_count_ > 0) {
    row_coef_.head(damping_count_).noalias() = projected_damping_.leftCols(damping_count_).transpose() * q;
    projected_damping_.leftCols(damping_count_).noalias() -= q * row_coef_.head(damping_count_).transpose();
  }
}

void HierarchicalQp::ProjectCachedAfresh(int m) {
  for (int j = 0; j < m; ++j) {
    if (!entered_(j)) continue;
    projected_.col(j) = rows_.col(j);
    ProjectOffFace(projected_.col(j));
  }
  for (int g = 0; g < damping_count_; ++g) {
    projected_damping_.col(g) = damping_weight_(g) * damping_dir_.col(g);
    ProjectOffFace(projected_damping_.col(g));
  }
}

// A constraint entered the face: rows that were well conditioned may now be close to dependent on it. Their free
// part off the locked directions and the face is the cached projection.
void HierarchicalQp::MeasureDependenceOnFace(int m) {
  if (!(params_.damping > 0)) return;
  for (int j = 0; j < m; ++j) {
    if (!in_objective_(j) || damped_(j) || !(row_norm_(j) > 0)) continue;
    MaybeDamp(j, projected_.col(j).norm() / row_norm_(j), projected_.col(j));
  }
}

// The objective's rows (level rows in it, then damping terms) decomposed as X = U L^T, U orthonormal in the free
// space off the face. Appending a row costs O(directions x dof); the face growing by one direction is a rank-one
// update of U and L (below); a row leaving the objective or a constraint leaving the face rebuilds it.
double HierarchicalQp::LsAppend(int source) {
  const int rows = ls_rows_, dirs = ls_dirs_;
  x_ = source >= 0 ? projected_.col(source) : projected_damping_.col(-source - 1);
  const double norm = source >= 0 ? row_norm_(source) : damping_weight_(-source - 1);
  ls_coef_.row(rows).head(dirs).setZero();
  for (int pass = 0; pass < 2 && dirs > 0; ++pass) {
    coef_.head(dirs).noalias() = ls_dir_.leftCols(dirs).transpose() * x_;
    x_.noalias() -= ls_dir_.leftCols(dirs) * coef_.head(dirs);
    ls_coef_.row(rows).head(dirs) += coef_.head(dirs).transpose();
  }
  ls_last_left_ = x_;
  const double left = x_.norm();
  if (left > params_.rank_tolerance * norm && dirs < dof() - rank_ - working_count_) {
    ls_dir_.col(dirs) = x_ / left;
    ls_coef_.col(dirs).head(rows).setZero();
    ls_coef_(rows, dirs) = left;
    ++ls_dirs_;
  } else {
    ls_triangular_ = false;
  }
  ls_source_(rows) = source;
  ++ls_rows_;
  return left;
}

void HierarchicalQp::LsRebuild(int m) {
  ls_rows_ = ls_dirs_ = 0;
  ls_triangular_ = true;
  ls_valid_ = true;
  for (int j = 0; j < m; ++j) {
    if (in_objective_(j)) LsAppend(j);
  }
  for (int g = 0; g < damping_count_; ++g) LsAppend(-(g + 1));
}

// The face took the unit direction q (orthogonal to the locked directions and the face before): every row loses
// its q component, X' = (I - q q^T) U L^T. With c = U^T q and t = sqrt(1 - |c|^2), U' = (U - q c^T)(I + b c c^T),
// b = 1 / (t (1 + t)), is orthonormal, and L' = L (I - e c c^T), e = 1 / (1 + t), gives X' = U' L'^T. When q lies in
// span(U) (t ~ 0) a direction is lost: rebuilt instead.
void HierarchicalQp::LsFaceGrew(const Eigen::Ref<const Eigen::VectorXd>& q) {
  if (!ls_valid_ || ls_dirs_ == 0) return;
  const int rows = ls_rows_, dirs = ls_dirs_;
  coef_.head(dirs).noalias() = ls_dir_.leftCols(dirs).transpose() * q;
  const double c2 = coef_.head(dirs).squaredNorm();
  if (!(c2 > 0)) return;
  if (c2 > 1 - 1e-8) {
    ls_valid_ = false;
    return;
  }
  const double t = std::sqrt(1 - c2);
  const double b = 1 / (t * (1 + t)), e = 1 / (1 + t);
  x_.noalias() = ls_dir_.leftCols(dirs) * coef_.head(dirs);
  x_ = b * x_ - (1 + b * c2) * q;
  ls_dir_.leftCols(dirs).noalias() += x_ * coef_.head(dirs).transpose();
  ls_lc_.head(rows).noalias() = ls_coef_.topLeftCorner(rows, dirs) * coef_.head(dirs);
  ls_coef_.topLeftCorner(rows, dirs).noalias() -= (e * ls_lc_.head(rows)) * coef_.head(dirs).transpose();
  ls_triangular_ = false;
}

void HierarchicalQp::SolveFace(LevelKind kind, int m) {
  if (kind == LevelKind::kIdentity) {
    step_ = identity_target_ - z_;
    ProjectOffFace(step_);
    return;
  }
  if (!ls_valid_) LsRebuild(m);
  const int rows = ls_rows_, dirs = ls_dirs_;
  for (int i = 0; i < rows; ++i) {
    const int source = ls_source_(i);
    if (source >= 0) {
      ls_rhs_(i) = target_(source) - row_value_(source);
    } else {
      const int g = -source - 1;
      ls_rhs_(i) = damping_weight_(g) * damping_dir_.col(g).dot(level_start_ - z_);
    }
  }
  if (dirs == 0) {
    step_.setZero();
    return;
  }
  if (ls_triangular_ && dirs == rows) {
    // Every row took a direction in order: L is lower triangular, and the rows are met exactly.
    for (int i = 0; i < rows; ++i) {
      double sum = ls_rhs_(i);
      for (int c = 0; c < i; ++c) sum -= ls_coef_(i, c) * ls_v_(c);
      ls_v_(i) = sum / ls_coef_(i, i);
    }
  } else {
    // min |L v - rhs| by a QR of L's columns (modified Gram-Schmidt, twice); L has full column rank (each column
    // had its own leading row when it was made, and the face's updates multiply L by an invertible matrix).
    for (int c = 0; c < dirs; ++c) {
      auto q = ls_q_.col(c).head(rows);
      q = ls_coef_.col(c).head(rows);
      ls_t_.col(c).head(dirs).setZero();
      for (int pass = 0; pass < 2; ++pass) {
        for (int p = 0; p < c; ++p) {
          const double r = ls_q_.col(p).head(rows).dot(q);
          q -= r * ls_q_.col(p).head(rows);
          ls_t_(p, c) += r;
        }
      }
      const double norm = q.norm();
      ls_t_(c, c) = norm;
      q /= norm;
    }
    for (int c = dirs - 1; c >= 0; --c) {
      double sum = ls_q_.col(c).head(rows).dot(ls_rhs_.head(rows));
      for (int p = c + 1; p < dirs; ++p) sum -= ls_t_(c, p) * ls_v_(p);
      ls_v_(c) = sum / ls_t_(c, c);
    }
  }
  step_.noalias() = ls_dir_.leftCols(dirs) * ls_v_.head(dirs);
}

int HierarchicalQp::FindRelease(LevelKind kind, int m) {
  // The objective's gradient at z, and the size of its terms (the gradient itself vanishes at a minimiser
  // without constraints, so it cannot be its own scale).
  double scale = 0;
  if (kind == LevelKind::kIdentity) {
    gradient_ = z_ - identity_target_;
    scale = gradient_.norm();
  } else {
    gradient_.setZero();
    for (int j = 0; j < m; ++j) {
      if (!in_objective_(j)) continue;
      const double residual = row_value_(j) - target_(j);
      gradient_ += rows_.col(j) * residual;
      scale += row_norm_(j) * std::abs(residual);
    }
    for (int g = 0; g < damping_count_; ++g) {
      const double w = damping_weight_(g);
      const double pull = w * w * damping_dir_.col(g).dot(z_ - level_start_);
      gradient_ += damping_dir_.col(g) * pull;
      scale += std::abs(pull);
    }
  }
  int release = -1;
  const int w = working_count_;
  if (w > 0) {
    // P_locked grad = sum_k lambda_k P_locked c_k: Q^T grad = R lambda. A constraint c^T z >= h may stay in the
    // face only with lambda >= 0.
    x_ = gradient_;
    ProjectOffLocked(x_);
    lambda_.head(w).noalias() = face_.leftCols(w).transpose() * x_;
    for (int a = w - 1; a >= 0; --a) {
      double sum = lambda_(a);
      for (int b = a + 1; b < w; ++b) sum -= face_r_(a, b) * lambda_(b);
      lambda_(a) = sum / face_r_(a, a);
    }
    double most = -kDependent * scale;
    for (int a = 0; a < w; ++a) {
      const double weighted = lambda_(a) * constraint_norm_(working_(a));
      if (weighted < most) {
        most = weighted;
        release = a;
      }
    }
    if (release >= 0) return release;
  }
  if (kind != LevelKind::kInequality) return -1;
  // A row in the objective held above its bound: its shortfall, the multiplier of a_j^T z + w_j >= t_j, is
  // negative, and it leaves the objective.
  double most = 0;
  for (int j = 0; j < m; ++j) {
    if (!in_objective_(j)) continue;
    const double shortfall = target_(j) - row_value_(j);
    if (shortfall < -kShort * (1 + std::abs(target_(j))) && shortfall < most) {
      most = shortfall;
      release = j;
    }
  }
  return release < 0 ? -1 : static_cast<int>(constraint_.cols()) + release;
}

void HierarchicalQp::SolveLevel(LevelKind kind, int m) {
  last_iterations_ = 0;
  if (rank_ == dof()) return;
  level_start_ = z_;
  damping_count_ = 0;
  working_count_ = 0;
  // An empty objective, grown as rows enter (each measured against the rows before it as it does).
  ls_valid_ = true;
  ls_triangular_ = true;
  ls_rows_ = ls_dirs_ = 0;
  const int h = constraints_;
  if (h > 0) {
    in_working_.head(h).setZero();
    skip_.head(h).setZero();
    constraint_value_.head(h).noalias() = constraint_.leftCols(h).transpose() * z_;
  }
  if (m > 0) {
    in_objective_.head(m).setZero();
    entered_.head(m).setZero();
    damped_.head(m).setZero();
    row_value_.head(m).noalias() = rows_.leftCols(m).transpose() * z_;
  }
  for (int j = 0; j < m; ++j) {
    // An equality level's rows are all in the objective; an inequality level's rows that are short of their
    // bound start in it (the others are met, with no shortfall).
    if (kind == LevelKind::kEquality || row_value_(j) < target_(j)) EnterObjective(j);
  }
  const int max_iterations = 2 * (m + h) + 2 * dof() + 10;
  const int row_code = static_cast<int>(constraint_.cols());
  bool optimal = false;
  for (int it = 0; it < max_iterations; ++it) {
    last_iterations_ = it + 1;
    SolveFace(kind, m);
    // A step of round-off is no step: it would let a constraint of zero slack block it for ever.
    const double step_norm = step_.norm();
    double alpha = 1.0;
    int blocking = -1;
    if (step_norm > 1e-14 * z_.norm()) {
      if (h > 0) {
        constraint_step_.head(h).noalias() = constraint_.leftCols(h).transpose() * step_;
        for (int k = 0; k < h; ++k) {
          if (in_working_(k) || skip_(k)) continue;
          const double cy = constraint_step_(k);
          if (!(cy < -kDependent * constraint_norm_(k) * step_norm)) continue;
          const double ratio = std::max(0.0, constraint_value_(k) - constraint_bound_(k)) / -cy;
          if (ratio < alpha) {
            alpha = ratio;
            blocking = k;
          }
        }
      }
      if (m > 0) row_step_.head(m).noalias() = rows_.leftCols(m).transpose() * step_;
      if (kind == LevelKind::kInequality) {
        for (int j = 0; j < m; ++j) {
          if (in_objective_(j)) continue;
          const double ay = row_step_(j);
          if (!(ay < -kDependent * row_norm_(j) * step_norm)) continue;
          const double ratio = std::max(0.0, row_value_(j) - target_(j)) / -ay;
          if (ratio < alpha) {
            alpha = ratio;
            blocking = row_code + j;
          }
        }
      }
      z_.noalias() += alpha * step_;
      if (h > 0) constraint_value_.head(h) += alpha * constraint_step_.head(h);
      if (m > 0) row_value_.head(m) += alpha * row_step_.head(m);
    }
    if (blocking >= row_code) {
      EnterObjective(blocking - row_code);  // a met row reached its bound: from here on it is held by the objective
      continue;
    }
    if (blocking >= 0) {
      if (AppendFace(blocking)) {
        ProjectCachedOff(face_.col(working_count_ - 1), m);
        LsFaceGrew(face_.col(working_count_ - 1));
        MeasureDependenceOnFace(m);
      } else {
        skip_(blocking) = 1;
      }
      continue;
    }
    const int release = FindRelease(kind, m);
    if (release < 0) {
      optimal = true;
      break;
    }
    if (release >= row_code) {
      in_objective_(release - row_code) = 0;
      ls_valid_ = false;
    } else {
      in_working_(working_(release)) = 0;
      for (int p = release; p + 1 < working_count_; ++p) working_(p) = working_(p + 1);
      --working_count_;
      RebuildFace();  // rare: a release follows a full step
      ProjectCachedAfresh(m);
      ls_valid_ = false;
    }
  }
  if (!optimal) ++cut_off_levels_;
  if (kind == LevelKind::kEquality) {
    for (int j = 0; j < m; ++j) Lock(rows_.col(j));  // the rows keep what they reached
  }
}

double HierarchicalQp::Predict(const JacobianRow& J_row, double drift) const {
  return J_row.dot(inv_sqrt_inertia_.cwiseProduct(z_).transpose()) + drift;
}

void HierarchicalQp::Wrench(Eigen::VectorXd* F) const { *F = sqrt_inertia_.cwiseProduct(z_); }

void HierarchicalQp::Acceleration(Eigen::VectorXd* qddot) const { *qddot = inv_sqrt_inertia_.cwiseProduct(z_); }

}  // namespace caging
