// Unit tests of the hierarchical QP (hierarchy.h). The reference it is held to is computed here, slowly and by
// another method: each level as a dense QP solved by enumerating its active sets (every subset of the higher
// inequality constraints held with equality, and for an inequality level every subset of its rows in the
// objective), each face solved by SVD and complete orthogonal decomposition, with the higher levels' optima as
// constraints. Thousands of seeded random hierarchies: equality, inequality and identity levels, feasible and
// infeasible, with dependent, duplicated and conflicting rows.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <vector>

#include "caging/control/hierarchy.h"

namespace caging {
namespace {

enum class Kind { kEquality, kInequality, kIdentity };

struct Level {
  Kind kind;
  Eigen::MatrixXd J;  // rows in qddot; identity levels: I
  Eigen::VectorXd drift, target;
};

struct Problem {
  Eigen::VectorXd inertia;
  std::vector<Level> levels;
};

HierarchyParams Params(double damping) {
  HierarchyParams p;
  p.damping = damping;
  return p;
}

int Capacity(const Problem& p, bool inequality_only) {
  int rows = 0;
  for (const Level& l : p.levels) {
    if (l.kind == Kind::kIdentity) continue;
    if (inequality_only && l.kind != Kind::kInequality) continue;
    rows = inequality_only ? rows + static_cast<int>(l.J.rows()) : std::max(rows, static_cast<int>(l.J.rows()));
  }
  return rows;
}

void AddTo(HierarchicalQp* qp, const Level& l) {
  switch (l.kind) {
    case Kind::kEquality: qp->AddEqualityLevel(l.J, l.drift, l.target); break;
    case Kind::kInequality: qp->AddInequalityLevel(l.J, l.drift, l.target); break;
    case Kind::kIdentity: qp->AddIdentityLevel(l.target, l.drift); break;
  }
}

Eigen::VectorXd Values(const HierarchicalQp& qp, const Level& l) {
  Eigen::VectorXd v(l.J.rows());
  for (int r = 0; r < l.J.rows(); ++r) v(r) = qp.Predict(l.J.row(r), l.drift(r));
  return v;
}

// What a level is measured by: an equality level's row accelerations, an inequality level's shortfalls.
Eigen::VectorXd Achieved(const Level& l, const Eigen::VectorXd& values) {
  if (l.kind != Kind::kInequality) return values;
  return (l.target - values).cwiseMax(0.0);
}

// The hierarchy's answer, level by level, each read right after its level was added and again at the end.
struct Solved {
  std::vector<Eigen::VectorXd> after_level, at_end;
  int cut_off = 0;
  double largest_acceleration = 0;  // |qddot|_inf at the end
};

Solved SolveWithQp(const Problem& p, double damping) {
  const int dof = static_cast<int>(p.inertia.size());
  HierarchicalQp qp(dof, Capacity(p, false), Capacity(p, true), Params(damping));
  qp.Start(p.inertia);
  Solved s;
  for (const Level& l : p.levels) {
    AddTo(&qp, l);
    s.after_level.push_back(Achieved(l, Values(qp, l)));
  }
  for (const Level& l : p.levels) s.at_end.push_back(Achieved(l, Values(qp, l)));
  s.cut_off = qp.cut_off_levels();
  Eigen::VectorXd qddot;
  qp.Acceleration(&qddot);
  s.largest_acceleration = qddot.cwiseAbs().maxCoeff();
  return s;
}

// --- The reference: z = M^{1/2} qddot coordinates, rows a = M^{-1/2} J^T. ---

struct Constraints {
  Eigen::MatrixXd E;  // E z = e
  Eigen::VectorXd e;
  Eigen::MatrixXd C;  // C z >= c
  Eigen::VectorXd c;
};

void Append(Eigen::MatrixXd* M, Eigen::VectorXd* v, const Eigen::MatrixXd& rows, const Eigen::VectorXd& values) {
  const Eigen::Index old = M->rows();
  M->conservativeResize(old + rows.rows(), rows.cols());
  v->conservativeResize(old + rows.rows());
  M->bottomRows(rows.rows()) = rows;
  v->tail(rows.rows()) = values;
}

// The minimum-norm least-squares solution of M x = b, singular values up to tol treated as zero (an absolute
// tolerance: a matrix of round-off is zero, whatever its own largest entry). M is padded with zero rows to be at
// least square, where JacobiSVD is reliable.
Eigen::VectorXd PseudoSolve(const Eigen::MatrixXd& M, const Eigen::VectorXd& b, double tol) {
  const Eigen::Index rows = std::max(M.rows(), M.cols());
  Eigen::MatrixXd padded = Eigen::MatrixXd::Zero(rows, M.cols());
  padded.topRows(M.rows()) = M;
  Eigen::VectorXd rhs = Eigen::VectorXd::Zero(rows);
  rhs.head(b.size()) = b;
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(padded, Eigen::ComputeThinU | Eigen::ComputeThinV);
  Eigen::VectorXd inv = svd.singularValues();
  for (Eigen::Index i = 0; i < inv.size(); ++i) inv(i) = inv(i) > tol ? 1 / inv(i) : 0;
  return svd.matrixV() * inv.asDiagonal() * svd.matrixU().transpose() * rhs;
}

// The minimum-norm minimiser of |A z - t| on {K z = k}, or false where K z = k has no solution.
bool FaceMinimiser(const Eigen::MatrixXd& K, const Eigen::VectorXd& k, const Eigen::MatrixXd& A,
                   const Eigen::VectorXd& t, Eigen::VectorXd* z) {
  const int dof = static_cast<int>(A.cols());
  Eigen::VectorXd zp = Eigen::VectorXd::Zero(dof);
  Eigen::MatrixXd N = Eigen::MatrixXd::Identity(dof, dof);
  if (K.rows() > 0) {
    zp = PseudoSolve(K, k, 1e-10 * (1 + K.cwiseAbs().maxCoeff()));
    if ((K * zp - k).norm() > 1e-9 * (1 + k.norm())) return false;
    // K = U S V^T: null(K) is spanned by the columns of V past the rank. K is padded with zero rows to be at
    // least square, where JacobiSVD's full V is reliable.
    Eigen::MatrixXd padded = Eigen::MatrixXd::Zero(std::max<Eigen::Index>(K.rows(), dof), dof);
    padded.topRows(K.rows()) = K;
    Eigen::JacobiSVD<Eigen::MatrixXd> svd(padded, Eigen::ComputeFullV);
    const double tol = 1e-10 * std::max(1.0, svd.singularValues().maxCoeff());
    int rank = 0;
    for (int i = 0; i < svd.singularValues().size(); ++i) rank += svd.singularValues()(i) > tol ? 1 : 0;
    N = svd.matrixV().rightCols(dof - rank);
  }
  if (N.cols() == 0 || A.rows() == 0) {
    *z = zp;
    return true;
  }
  const Eigen::MatrixXd AN = A * N;
  const Eigen::VectorXd y = PseudoSolve(AN, t - A * zp, 1e-10 * (1 + A.cwiseAbs().maxCoeff()));
  *z = zp + N * y;
  return true;
}

double TrueObjective(Kind kind, const Eigen::MatrixXd& A, const Eigen::VectorXd& t, const Eigen::VectorXd& z) {
  const Eigen::VectorXd r = t - A * z;
  return kind == Kind::kInequality ? r.cwiseMax(0.0).squaredNorm() : r.squaredNorm();
}

// One level's optimum over the constraints, by enumerating active sets.
Eigen::VectorXd ReferenceLevel(Kind kind, const Eigen::MatrixXd& A, const Eigen::VectorXd& t, const Constraints& h) {
  const int nc = static_cast<int>(h.C.rows());
  const int nw = kind == Kind::kInequality ? static_cast<int>(A.rows()) : 0;
  Eigen::VectorXd best;
  double best_value = std::numeric_limits<double>::infinity();
  for (long mask = 0; mask < (1L << (nc + nw)); ++mask) {
    Eigen::MatrixXd K = h.E;
    Eigen::VectorXd k = h.e;
    for (int i = 0; i < nc; ++i) {
      if (mask & (1L << i)) Append(&K, &k, h.C.row(i), h.c.segment<1>(i));
    }
    Eigen::MatrixXd Aw(0, A.cols());
    Eigen::VectorXd tw(0);
    if (kind == Kind::kInequality) {
      for (int j = 0; j < nw; ++j) {
        if (mask & (1L << (nc + j))) Append(&Aw, &tw, A.row(j), t.segment<1>(j));
      }
    } else {
      Aw = A;
      tw = t;
    }
    Eigen::VectorXd z;
    if (!FaceMinimiser(K, k, Aw, tw, &z)) continue;
    if (nc > 0 && ((h.C * z - h.c).array() < -1e-9 * (1 + h.c.cwiseAbs().maxCoeff())).any()) continue;
    const double value = TrueObjective(kind, A, t, z);
    if (best.size() == 0 || value < best_value - 1e-13 * (1 + best_value)) {
      best_value = value;
      best = z;
    }
  }
  return best;
}

std::vector<Eigen::VectorXd> SolveByEnumeration(const Problem& p) {
  const int dof = static_cast<int>(p.inertia.size());
  const Eigen::VectorXd inv_sqrt = p.inertia.cwiseSqrt().cwiseInverse();
  Constraints h{Eigen::MatrixXd(0, dof), Eigen::VectorXd(0), Eigen::MatrixXd(0, dof), Eigen::VectorXd(0)};
  std::vector<Eigen::VectorXd> achieved;
  for (const Level& l : p.levels) {
    // An identity level is measured in the kinetic metric: |z - M^{1/2} (target - drift)|.
    const bool identity = l.kind == Kind::kIdentity;
    const Eigen::MatrixXd A =
        identity ? Eigen::MatrixXd::Identity(dof, dof) : Eigen::MatrixXd(l.J * inv_sqrt.asDiagonal());
    const Eigen::VectorXd t = identity ? Eigen::VectorXd(p.inertia.cwiseSqrt().cwiseProduct(l.target - l.drift))
                                       : Eigen::VectorXd(l.target - l.drift);
    const Eigen::VectorXd z = ReferenceLevel(l.kind, A, t, h);
    if (z.size() != dof) {
      throw std::logic_error("the enumeration found no feasible face for level " + std::to_string(achieved.size()) +
                             " of kind " + std::to_string(static_cast<int>(l.kind)) + ", " +
                             std::to_string(h.E.rows()) + " equalities, " + std::to_string(h.C.rows()) +
                             " inequalities, dof " + std::to_string(dof));
    }
    const Eigen::VectorXd values = A * z;
    achieved.push_back(Achieved(l, (identity ? Eigen::VectorXd(inv_sqrt.cwiseProduct(z)) : values) + l.drift));
    if (l.kind == Kind::kInequality) {
      Append(&h.C, &h.c, A, t - (t - values).cwiseMax(0.0));
    } else {
      Append(&h.E, &h.e, A, values);
    }
  }
  return achieved;
}

// --- Random hierarchies ---

Eigen::VectorXd RandomInertia(int dof, std::mt19937* rng) {
  std::uniform_real_distribution<double> m(0.5, 3.0);
  Eigen::VectorXd inertia(dof);
  for (int k = 0; k < dof; ++k) inertia(k) = m(*rng);
  return inertia;
}

// 2-5 levels on up to 12 variables; rows are random, or copies and combinations of earlier rows (dependent,
// rank-deficient levels; with other targets, conflicting ones); inequality bounds met or violated at rest.
Problem RandomProblem(std::mt19937* rng, int max_inequality_rows) {
  std::normal_distribution<double> normal;
  std::uniform_int_distribution<int> dof_dist(2, 12), level_dist(2, 5), rows_dist(1, 4);
  std::uniform_real_distribution<double> unit(0, 1);
  Problem p;
  const int dof = dof_dist(*rng);
  p.inertia = RandomInertia(dof, rng);
  const int levels = level_dist(*rng);
  std::vector<Eigen::RowVectorXd> earlier;
  int inequality_rows = 0;
  for (int l = 0; l < levels; ++l) {
    Level level;
    const double pick = unit(*rng);
    const bool last = l == levels - 1;
    level.kind = (last && pick < 0.2 && dof <= 12) ? Kind::kIdentity
                 : pick < 0.55                      ? Kind::kInequality
                                                    : Kind::kEquality;
    if (level.kind == Kind::kInequality && inequality_rows >= max_inequality_rows) level.kind = Kind::kEquality;
    if (level.kind == Kind::kIdentity) {
      level.J = Eigen::MatrixXd::Identity(dof, dof);
      level.drift = Eigen::VectorXd::NullaryExpr(dof, [&] { return normal(*rng); });
      level.target = Eigen::VectorXd::NullaryExpr(dof, [&] { return 2 * normal(*rng); });
      p.levels.push_back(level);
      break;
    }
    int rows = rows_dist(*rng);
    if (level.kind == Kind::kInequality) rows = std::min(rows, max_inequality_rows - inequality_rows);
    level.J.resize(rows, dof);
    level.drift.resize(rows);
    level.target.resize(rows);
    for (int r = 0; r < rows; ++r) {
      const double how = unit(*rng);
      Eigen::RowVectorXd row = Eigen::RowVectorXd::NullaryExpr(dof, [&] { return normal(*rng); });
      if (how < 0.15 && !earlier.empty()) {
        row = earlier[std::uniform_int_distribution<size_t>(0, earlier.size() - 1)(*rng)];  // a copy
        if (unit(*rng) < 0.5) row = -row;  // or its opposite: conflicts for inequalities
      } else if (how < 0.3 && earlier.size() >= 2) {
        row = normal(*rng) * earlier[0] + normal(*rng) * earlier.back();  // a combination
      }
      level.J.row(r) = row;
      level.drift(r) = normal(*rng);
      level.target(r) = 2 * normal(*rng);
      earlier.push_back(row);
    }
    if (level.kind == Kind::kInequality) inequality_rows += rows;
    p.levels.push_back(level);
  }
  return p;
}

double Scale(const Level& l) { return 1 + l.target.cwiseAbs().maxCoeff() + l.drift.cwiseAbs().maxCoeff(); }

TEST(Hierarchy, EqualsTheLexicographicOptimumOfRandomHierarchies) {
  std::mt19937 rng(2901);
  int cases = 0, with_inequality_active = 0, infeasible_levels = 0;
  for (int trial = 0; trial < 2500; ++trial) {
    const Problem p = RandomProblem(&rng, 7);
    const Solved qp = SolveWithQp(p, 0.0);
    std::vector<Eigen::VectorXd> reference;
    try {
      reference = SolveByEnumeration(p);
    } catch (const std::logic_error& e) {
      FAIL() << "trial " << trial << ": " << e.what();
    }
    ASSERT_EQ(qp.cut_off, 0) << "trial " << trial;
    for (size_t l = 0; l < p.levels.size(); ++l) {
      const double tol = 1e-9 * Scale(p.levels[l]) * (1 + reference[l].cwiseAbs().maxCoeff());
      ASSERT_LT((qp.after_level[l] - reference[l]).cwiseAbs().maxCoeff(), tol)
          << "trial " << trial << ", level " << l << " of " << p.levels.size() << "\nqp:  "
          << qp.after_level[l].transpose() << "\nref: " << reference[l].transpose() << "\nobjectives: qp "
          << (qp.after_level[l] - p.levels[l].target).squaredNorm() << ", reference "
          << (reference[l] - p.levels[l].target).squaredNorm();
      ASSERT_LT((qp.at_end[l] - reference[l]).cwiseAbs().maxCoeff(), tol) << "trial " << trial << ", level " << l;
      if (p.levels[l].kind == Kind::kInequality && reference[l].maxCoeff() > 1e-6) ++infeasible_levels;
      if (p.levels[l].kind == Kind::kInequality && l > 0) ++with_inequality_active;
    }
    ++cases;
  }
  EXPECT_EQ(cases, 2500);
  // The draw covers what it should: inequality levels below others, and some that cannot be met.
  EXPECT_GT(with_inequality_active, 1000);
  EXPECT_GT(infeasible_levels, 300);
}

TEST(Hierarchy, LowerLevelsNeverChangeWhatHigherLevelsReach) {
  // Strict priority: perturbing the targets, bounds and drifts of every level below l (and adding one more
  // level) leaves what levels 0..l reach unchanged, with or without damping.
  std::mt19937 rng(2902);
  std::normal_distribution<double> normal;
  for (double damping : {0.0, 0.1}) {
    for (int trial = 0; trial < 800; ++trial) {
      Problem p = RandomProblem(&rng, 12);
      const Solved base = SolveWithQp(p, damping);
      const size_t keep = std::uniform_int_distribution<size_t>(0, p.levels.size() - 1)(rng);
      Problem q = p;
      for (size_t l = keep + 1; l < q.levels.size(); ++l) {
        for (int r = 0; r < q.levels[l].target.size(); ++r) q.levels[l].target(r) += 5 * normal(rng);
      }
      if (q.levels.back().kind != Kind::kIdentity) {
        const int dof = static_cast<int>(p.inertia.size());
        Level extra{Kind::kInequality, Eigen::MatrixXd::NullaryExpr(3, dof, [&] { return normal(rng); }),
                    Eigen::VectorXd::Zero(3), Eigen::VectorXd::Constant(3, 10.0)};
        q.levels.push_back(extra);
      }
      const Solved changed = SolveWithQp(q, damping);
      // What a higher level reaches may move by the round-off of the lower levels' steps, no more.
      const double largest = std::max(base.largest_acceleration, changed.largest_acceleration);
      for (size_t l = 0; l <= keep; ++l) {
        const double round_off = largest * p.levels[l].J.cwiseAbs().maxCoeff() * p.inertia.size();
        ASSERT_LT((changed.at_end[l] - base.at_end[l]).cwiseAbs().maxCoeff(),
                  1e-12 * (Scale(p.levels[l]) + round_off))
            << "damping " << damping << ", trial " << trial << ", level " << l << " (kept 0.." << keep << ")";
      }
    }
  }
}

TEST(Hierarchy, SingleLevelIsTheWeightedInverse) {
  // One full-rank level meets its targets exactly with F = J^T (J M^-1 J^T)^-1 (target - drift), damped or not.
  std::mt19937 rng(41);
  std::normal_distribution<double> normal;
  for (double damping : {0.0, 0.1}) {
    for (int trial = 0; trial < 20; ++trial) {
      const int dof = 6 + trial % 4, rows = 1 + trial % 5;
      const Eigen::VectorXd M = RandomInertia(dof, &rng);
      const Eigen::MatrixXd J = Eigen::MatrixXd::NullaryExpr(rows, dof, [&] { return normal(rng); });
      const Eigen::VectorXd drift = Eigen::VectorXd::NullaryExpr(rows, [&] { return normal(rng); });
      const Eigen::VectorXd target = Eigen::VectorXd::NullaryExpr(rows, [&] { return normal(rng); });
      HierarchicalQp qp(dof, rows, 0, Params(damping));
      qp.Start(M);
      qp.AddEqualityLevel(J, drift, target);
      EXPECT_EQ(qp.rank(), rows);
      Eigen::VectorXd F, qddot;
      qp.Wrench(&F);
      qp.Acceleration(&qddot);
      const Eigen::MatrixXd Minv = M.cwiseInverse().asDiagonal();
      const Eigen::VectorXd expected = J.transpose() * (J * Minv * J.transpose()).ldlt().solve(target - drift);
      EXPECT_LT((F - expected).norm(), 1e-9 * (1 + expected.norm()));
      EXPECT_LT((qddot - Minv * F).norm(), 1e-12 * (1 + qddot.norm()));
      // A well-conditioned row gets exactly its target: no damping where none is needed.
      EXPECT_LT((J * qddot + drift - target).cwiseAbs().maxCoeff(), 1e-12 * (1 + target.cwiseAbs().maxCoeff()));
    }
  }
}

// Two rows in the plane: a higher one along x, a lower one at angle theta from it.
struct NearlyDependent {
  double theta;
  Eigen::VectorXd qddot;
  double lower_value;
};

NearlyDependent SolveAtAngle(double theta, double damping, bool higher_is_inequality) {
  const Eigen::Vector2d M(1.0, 1.0);
  Eigen::MatrixXd high(1, 2), low(1, 2);
  high << 1, 0;
  low << std::cos(theta), std::sin(theta);
  HierarchicalQp qp(2, 1, 1, Params(damping));
  qp.Start(M);
  if (higher_is_inequality) {
    // Met at rest and held at its bound by the lower row, which pulls against it.
    qp.AddInequalityLevel(high, Eigen::VectorXd::Zero(1), Eigen::VectorXd::Zero(1));
    qp.AddEqualityLevel(low, Eigen::VectorXd::Zero(1), Eigen::VectorXd::Constant(1, -1.0));
  } else {
    qp.AddEqualityLevel(high, Eigen::VectorXd::Zero(1), Eigen::VectorXd::Zero(1));
    qp.AddEqualityLevel(low, Eigen::VectorXd::Zero(1), Eigen::VectorXd::Constant(1, 1.0));
  }
  NearlyDependent out{theta, Eigen::VectorXd(), 0};
  qp.Acceleration(&out.qddot);
  out.lower_value = qp.Predict(low.row(0), 0.0);
  return out;
}

TEST(Hierarchy, DampingActsOnlyAsARowApproachesDependence) {
  const double lambda = 0.1;
  for (bool inequality : {false, true}) {
    const double target = inequality ? -1.0 : 1.0;
    for (double s : {0.5, 0.2, 0.1000001}) {
      // s >= damping: exactly the target, even with the higher row held.
      const NearlyDependent r = SolveAtAngle(std::asin(s), lambda, inequality);
      EXPECT_NEAR(r.lower_value, target, 1e-12) << "s = " << s;
    }
    for (double s : {0.09, 0.05, 1e-2, 1e-3, 1e-5}) {
      // s < damping: the fraction s^2 / damping^2 of the target, with a step of at most |target| / damping.
      const NearlyDependent r = SolveAtAngle(std::asin(s), lambda, inequality);
      EXPECT_NEAR(r.lower_value, target * s * s / (lambda * lambda), 1e-9) << "s = " << s;
      EXPECT_LE(r.qddot.norm(), 1.0 / lambda + 1e-9) << "s = " << s;
      if (inequality) {
        EXPECT_GE(r.qddot(0), -1e-12);  // the higher inequality still holds
      } else {
        EXPECT_NEAR(r.qddot(0), 0.0, 1e-12);
      }
    }
    // Without damping the same rows are met exactly, whatever it costs.
    const NearlyDependent exact = SolveAtAngle(std::asin(1e-3), 0.0, inequality);
    EXPECT_NEAR(exact.lower_value, target, 1e-9);
    EXPECT_GT(exact.qddot.norm(), 900.0);
  }
}

TEST(Hierarchy, DependentRowAddsNoDirection) {
  Eigen::MatrixXd J(3, 4);
  J << 1, 0, 0, 0,  //
      0, 1, 0, 0,   //
      1, 1, 0, 0;   // = row 0 + row 1, with a target they do not sum to: the level's least squares
  HierarchicalQp qp(4, 3, 0, Params(0.1));
  qp.Start(Eigen::Vector4d::Ones());
  qp.AddEqualityLevel(J, Eigen::Vector3d::Zero(), Eigen::Vector3d(1, 1, 5));
  EXPECT_EQ(qp.rank(), 2);
  // min (x - 1)^2 + (y - 1)^2 + (x + y - 5)^2: x = y = 2.
  Eigen::VectorXd qddot;
  qp.Acceleration(&qddot);
  EXPECT_NEAR(qddot(0), 2.0, 1e-12);
  EXPECT_NEAR(qddot(1), 2.0, 1e-12);
}

TEST(Hierarchy, ConflictingInequalityRowsShareTheShortfall) {
  // a^T qddot >= 1 and -a^T qddot >= 0.5 on one level: each falls short by 0.75, and a lower level cannot move
  // the shared direction.
  Eigen::MatrixXd J(2, 3);
  J << 1, 0, 0, -1, 0, 0;
  HierarchicalQp qp(3, 2, 2, Params(0.1));
  qp.Start(Eigen::Vector3d::Ones());
  EXPECT_EQ(qp.AddInequalityLevel(J, Eigen::Vector2d::Zero(), Eigen::Vector2d(1.0, 0.5)), 2);
  Eigen::MatrixXd pull(1, 3);
  pull << 1, 1, 0;
  qp.AddEqualityLevel(pull, Eigen::VectorXd::Zero(1), Eigen::VectorXd::Constant(1, 7.0));
  Eigen::VectorXd qddot;
  qp.Acceleration(&qddot);
  EXPECT_NEAR(qddot(0), 0.25, 1e-12);
  EXPECT_NEAR(qddot(1), 6.75, 1e-12);
}

TEST(Hierarchy, MetInequalityRowsAreKeptByLowerLevels) {
  // The failure the two-pass cascade had: a row its level already met, pushed below its bound by a lower level.
  Eigen::MatrixXd high(1, 2), low(1, 2);
  high << 1, 0;  // qddot_x >= -0.3
  low << 1, 1;   // qddot_x + qddot_y = -20
  HierarchicalQp qp(2, 1, 1, Params(0.1));
  qp.Start(Eigen::Vector2d(1, 2));
  EXPECT_EQ(qp.AddInequalityLevel(high, Eigen::VectorXd::Zero(1), Eigen::VectorXd::Constant(1, -0.3)), 0);
  qp.AddEqualityLevel(low, Eigen::VectorXd::Zero(1), Eigen::VectorXd::Constant(1, -20.0));
  EXPECT_GE(qp.Predict(high.row(0), 0.0), -0.3 - 1e-12);
  EXPECT_NEAR(qp.Predict(low.row(0), 0.0), -20.0, 1e-12);
}

TEST(Hierarchy, IdentityLevelIsTheClosestAccelerationTheHigherLevelsAllow) {
  // min |M^1/2 (qddot - target)| subject to qddot_0 + qddot_1 >= 1: the projection in the kinetic metric.
  const Eigen::Vector3d M(1.0, 4.0, 2.0);
  Eigen::MatrixXd J(1, 3);
  J << 1, 1, 0;
  HierarchicalQp qp(3, 1, 1, Params(0.1));
  qp.Start(M);
  qp.AddInequalityLevel(J, Eigen::VectorXd::Zero(1), Eigen::VectorXd::Ones(1));
  qp.AddIdentityLevel(Eigen::Vector3d(-1, -1, 3), Eigen::Vector3d::Zero());
  EXPECT_EQ(qp.rank(), 3);
  Eigen::VectorXd qddot;
  qp.Acceleration(&qddot);
  // Lagrange: M (q - t) = mu (1, 1, 0), q0 + q1 = 1 -> q = t + mu (1/1, 1/4, 0), mu (1 + 1/4) = 3.
  const double mu = 3 / 1.25;
  EXPECT_NEAR(qddot(0), -1 + mu, 1e-12);
  EXPECT_NEAR(qddot(1), -1 + mu / 4, 1e-12);
  EXPECT_NEAR(qddot(2), 3, 1e-12);
}

TEST(Hierarchy, RejectsBadSizes) {
  EXPECT_THROW(HierarchicalQp(0, 0, 0, HierarchyParams{}), std::invalid_argument);
  EXPECT_THROW(HierarchicalQp(3, -1, 0, HierarchyParams{}), std::invalid_argument);
  HierarchyParams bad_rank;
  bad_rank.rank_tolerance = 0;
  EXPECT_THROW(HierarchicalQp(3, 0, 0, bad_rank), std::invalid_argument);
  EXPECT_THROW(HierarchicalQp(3, 0, 0, Params(-1.0)), std::invalid_argument);
  HierarchicalQp qp(3, 1, 1, HierarchyParams{});
  EXPECT_THROW(qp.Start(Eigen::Vector3d(1, 0, 1)), std::invalid_argument);
  qp.Start(Eigen::Vector3d::Ones());
  EXPECT_THROW(qp.AddEqualityLevel(Eigen::MatrixXd::Ones(2, 3), Eigen::Vector2d::Zero(), Eigen::Vector2d::Zero()),
               std::invalid_argument);
  EXPECT_THROW(qp.AddIdentityLevel(Eigen::Vector2d::Zero(), Eigen::Vector2d::Zero()), std::invalid_argument);
}

}  // namespace
}  // namespace caging
