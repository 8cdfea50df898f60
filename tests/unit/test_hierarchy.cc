// Unit tests of the priority cascade (hierarchy.h): the weighted inverse of paper eq. (29), strict priorities,
// identity levels, rank loss and damping, inequality levels. Expected values are computed here with dense
// linear algebra, independently of the cascade's Gram-Schmidt.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <numeric>
#include <random>
#include <stdexcept>
#include <vector>

#include "caging/hierarchy.h"

namespace caging {
namespace {

struct Level {
  Eigen::MatrixXd J;
  Eigen::VectorXd drift, target;
};

Level RandomLevel(int rows, int dof, std::mt19937* rng) {
  std::normal_distribution<double> normal;
  Level l{Eigen::MatrixXd(rows, dof), Eigen::VectorXd(rows), Eigen::VectorXd(rows)};
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < dof; ++c) l.J(r, c) = normal(*rng);
    l.drift(r) = normal(*rng);
    l.target(r) = 2 * normal(*rng);
  }
  return l;
}

Eigen::VectorXd RandomInertia(int dof, std::mt19937* rng) {
  std::uniform_real_distribution<double> m(0.5, 3.0);
  Eigen::VectorXd inertia(dof);
  for (int k = 0; k < dof; ++k) inertia(k) = m(*rng);
  return inertia;
}

void AddLevel(PriorityCascade* cascade, const Level& l) {
  for (int r = 0; r < l.J.rows(); ++r) cascade->AddRow(l.J.row(r), l.drift(r), l.target(r));
}

std::vector<double> Predictions(const PriorityCascade& cascade, const Level& l) {
  std::vector<double> out;
  for (int r = 0; r < l.J.rows(); ++r) out.push_back(cascade.Predict(l.J.row(r), l.drift(r)));
  return out;
}

Eigen::VectorXd WrenchOf(const PriorityCascade& c) {
  Eigen::VectorXd F;
  c.Wrench(&F);
  return F;
}
Eigen::VectorXd AccelerationOf(const PriorityCascade& c) {
  Eigen::VectorXd a;
  c.Acceleration(&a);
  return a;
}

HierarchyParams Params(double damping, double rank_tolerance = 1e-6) {
  HierarchyParams p;
  p.damping = damping;
  p.rank_tolerance = rank_tolerance;
  return p;
}

// min |s|^2 subject to P^T s >= r, by enumerating active sets (small m only): the exact solution an inequality
// level should approach.
Eigen::VectorXd SolveSmallQp(const Eigen::MatrixXd& P, const Eigen::VectorXd& r) {
  const int m = static_cast<int>(P.cols());
  Eigen::VectorXd best;
  double best_norm = INFINITY;
  for (int mask = 0; mask < (1 << m); ++mask) {
    std::vector<int> active;
    for (int j = 0; j < m; ++j)
      if (mask & (1 << j)) active.push_back(j);
    Eigen::VectorXd s = Eigen::VectorXd::Zero(P.rows());
    Eigen::VectorXd lambda;
    if (!active.empty()) {
      Eigen::MatrixXd Pa(P.rows(), active.size());
      Eigen::VectorXd ra(active.size());
      for (size_t k = 0; k < active.size(); ++k) {
        Pa.col(k) = P.col(active[k]);
        ra(k) = r(active[k]);
      }
      lambda = (Pa.transpose() * Pa).ldlt().solve(ra);
      if ((lambda.array() < -1e-12).any()) continue;
      s = Pa * lambda;
    }
    if (((P.transpose() * s - r).array() < -1e-9).any()) continue;
    if (s.norm() < best_norm) {
      best_norm = s.norm();
      best = s;
    }
  }
  return best;
}

TEST(Hierarchy, SingleLevelIsWeightedInverse) {
  // Without damping, one full-rank level meets its targets exactly with F = J^T (J M^-1 J^T)^-1 (target - drift).
  std::mt19937 rng(41);
  for (int trial = 0; trial < 20; ++trial) {
    const int dof = 6 + trial % 4, rows = 1 + trial % 5;
    const Eigen::VectorXd M = RandomInertia(dof, &rng);
    const Level l = RandomLevel(rows, dof, &rng);
    PriorityCascade cascade(dof, 0, Params(0.0));
    cascade.Start(M);
    AddLevel(&cascade, l);
    EXPECT_EQ(cascade.rank(), rows);
    const Eigen::VectorXd F = WrenchOf(cascade);
    const Eigen::MatrixXd Minv = M.cwiseInverse().asDiagonal();
    const Eigen::VectorXd F_expected =
        l.J.transpose() * (l.J * Minv * l.J.transpose()).ldlt().solve(l.target - l.drift);
    EXPECT_LT((F - F_expected).norm(), 1e-9 * (1 + F_expected.norm()));
    const Eigen::VectorXd qddot = AccelerationOf(cascade);
    EXPECT_LT((qddot - Minv * F).norm(), 1e-12 * (1 + qddot.norm()));
    EXPECT_LT((l.J * qddot + l.drift - l.target).cwiseAbs().maxCoeff(), 1e-9);
  }
}

TEST(Hierarchy, DampingOnlySlightlyShortensAWellConditionedLevel) {
  // With a small damping (1e-3) a well conditioned level gets its target up to a relative damping^2 / s^2.
  std::mt19937 rng(42);
  const int dof = 6;
  const Eigen::VectorXd M = RandomInertia(dof, &rng);
  const Level l = RandomLevel(3, dof, &rng);
  PriorityCascade cascade(dof, 0, Params(1e-3));
  cascade.Start(M);
  AddLevel(&cascade, l);
  const Eigen::VectorXd qddot = AccelerationOf(cascade);
  EXPECT_LT((l.J * qddot + l.drift - l.target).cwiseAbs().maxCoeff(), 1e-4 * (1 + l.target.cwiseAbs().maxCoeff()));
}

TEST(Hierarchy, LowerLevelsDoNotDisturbHigherOnes) {
  std::mt19937 rng(43);
  std::uniform_int_distribution<int> dof_dist(6, 12), level_dist(2, 4);
  int checked = 0;
  for (int trial = 0; trial < 60; ++trial) {
    const int dof = dof_dist(rng), L = level_dist(rng);
    // Rows per level, at least one each, total < dof.
    std::vector<int> rows(L, 1);
    std::uniform_int_distribution<int> pick(0, L - 1);
    for (int extra = std::uniform_int_distribution<int>(0, dof - 1 - L)(rng); extra > 0; --extra) ++rows[pick(rng)];
    const Eigen::VectorXd M = RandomInertia(dof, &rng);
    std::vector<Level> levels;
    for (int l = 0; l < L; ++l) levels.push_back(RandomLevel(rows[l], dof, &rng));

    PriorityCascade a(dof, 0, HierarchyParams{});
    a.Start(M);
    for (const Level& l : levels) AddLevel(&a, l);
    ASSERT_EQ(a.rank(), std::accumulate(rows.begin(), rows.end(), 0));
    const Eigen::VectorXd F_a = WrenchOf(a);

    for (int cut = 1; cut < L; ++cut) {
      // Replace every level from `cut` down by new rows and targets, then close with an identity level.
      PriorityCascade b(dof, 0, HierarchyParams{});
      b.Start(M);
      for (int l = 0; l < cut; ++l) AddLevel(&b, levels[l]);
      for (int l = cut; l < L; ++l) AddLevel(&b, RandomLevel(rows[l], dof, &rng));
      const Level identity = RandomLevel(dof, dof, &rng);
      b.AddIdentityLevel(identity.target, identity.drift);
      EXPECT_GT((WrenchOf(b) - F_a).norm(), 1e-3);  // the lower levels did change the solution
      for (int l = 0; l < cut; ++l) {
        const std::vector<double> pa = Predictions(a, levels[l]), pb = Predictions(b, levels[l]);
        for (size_t r = 0; r < pa.size(); ++r) {
          EXPECT_NEAR(pb[r], pa[r], 1e-9 * (1 + std::abs(pa[r]))) << "trial " << trial << " level " << l;
          ++checked;
        }
      }
    }
  }
  EXPECT_GT(checked, 100);
}

TEST(Hierarchy, IdentityLevelIsClosestInKineticMetric) {
  std::mt19937 rng(44);
  for (int trial = 0; trial < 20; ++trial) {
    const int dof = 7;
    const Eigen::VectorXd M = RandomInertia(dof, &rng);
    const Level high = RandomLevel(1 + trial % 4, dof, &rng);
    const Level identity = RandomLevel(dof, dof, &rng);
    PriorityCascade cascade(dof, 0, HierarchyParams{});
    cascade.Start(M);
    AddLevel(&cascade, high);
    const std::vector<double> before = Predictions(cascade, high);
    const Eigen::VectorXd c = high.J * AccelerationOf(cascade);  // the rows' J qddot, to be kept
    cascade.AddIdentityLevel(identity.target, identity.drift);
    const std::vector<double> after = Predictions(cascade, high);
    for (size_t r = 0; r < before.size(); ++r) EXPECT_NEAR(after[r], before[r], 1e-9 * (1 + std::abs(before[r])));
    // min (x - t)^T M (x - t) s.t. J x = c: x = t + M^-1 J^T (J M^-1 J^T)^-1 (c - J t).
    const Eigen::VectorXd t = identity.target - identity.drift;
    const Eigen::MatrixXd Minv = M.cwiseInverse().asDiagonal();
    const Eigen::VectorXd x =
        t + Minv * high.J.transpose() * (high.J * Minv * high.J.transpose()).ldlt().solve(c - high.J * t);
    EXPECT_LT((AccelerationOf(cascade) - x).norm(), 1e-9 * (1 + x.norm()));
    EXPECT_EQ(cascade.rank(), dof);
    // Every direction is taken: nothing more can be added.
    EXPECT_FALSE(cascade.AddRow(RandomLevel(1, dof, &rng).J.row(0), 0.0, 1.0));
  }
  // Alone, an identity level gives exactly its target.
  PriorityCascade alone(3, 0, HierarchyParams{});
  alone.Start(Eigen::Vector3d(1.0, 2.0, 0.5));
  alone.AddIdentityLevel(Eigen::Vector3d(1.0, -2.0, 3.0), Eigen::Vector3d(0.5, 0.5, 0.5));
  EXPECT_LT((AccelerationOf(alone) - Eigen::Vector3d(0.5, -2.5, 2.5)).norm(), 1e-14);
}

TEST(Hierarchy, DependentRowIsDropped) {
  std::mt19937 rng(45);
  const int dof = 6;
  const Eigen::VectorXd M = RandomInertia(dof, &rng);
  const Level l = RandomLevel(2, dof, &rng);
  PriorityCascade cascade(dof, 0, HierarchyParams{});
  cascade.Start(M);
  EXPECT_TRUE(cascade.AddRow(l.J.row(0), l.drift(0), l.target(0)));
  EXPECT_TRUE(cascade.AddRow(l.J.row(1), l.drift(1), l.target(1)));
  const Eigen::VectorXd F = WrenchOf(cascade);
  const Eigen::RowVectorXd same = l.J.row(0);
  const Eigen::RowVectorXd multiple = -2.5 * l.J.row(1);
  const Eigen::RowVectorXd combination = 0.3 * l.J.row(0) - 1.7 * l.J.row(1);
  EXPECT_FALSE(cascade.AddRow(same, 0.0, 100.0));
  EXPECT_FALSE(cascade.AddRow(multiple, 0.0, -100.0));
  EXPECT_FALSE(cascade.AddRow(combination, 0.0, 50.0));
  EXPECT_FALSE(cascade.AddRow(Eigen::RowVectorXd::Zero(dof), 0.0, 1.0));
  EXPECT_EQ(cascade.rank(), 2);
  EXPECT_LT((WrenchOf(cascade) - F).norm(), 1e-12 * (1 + F.norm()));
  // With the default tolerance, a perturbation of 1e-9 is still dependent.
  Eigen::RowVectorXd nearly = l.J.row(0);
  nearly(3) += 1e-9;
  EXPECT_FALSE(cascade.AddRow(nearly, 0.0, 100.0));
}

TEST(Hierarchy, NearlyDependentRowIsDampedNotBlownUp) {
  // A tolerance below the perturbation keeps the row: the damped step along it is at most residual/(2 damping |a|)
  // in z = M^{-1/2} F, with a = J M^{-1/2}, whatever the relative projected norm s.
  std::mt19937 rng(46);
  const int dof = 6;
  const Eigen::VectorXd M = RandomInertia(dof, &rng);
  const double damping = 1e-3;
  for (double perturbation : {1e-9, 1e-6, 1e-3 /* s ~ damping: the worst case */, 1e-1}) {
    const Level l = RandomLevel(2, dof, &rng);
    PriorityCascade cascade(dof, 0, Params(damping, 1e-14));
    cascade.Start(M);
    ASSERT_TRUE(cascade.AddRow(l.J.row(0), l.drift(0), l.target(0)));
    const Eigen::VectorXd F0 = WrenchOf(cascade);
    Eigen::RowVectorXd nearly = l.J.row(0);
    Eigen::RowVectorXd noise = l.J.row(1);
    nearly += perturbation * l.J.row(0).norm() * noise / noise.norm();
    const double target = 10.0;
    const double residual = target - cascade.Predict(nearly, 0.0);
    ASSERT_TRUE(cascade.AddRow(nearly, 0.0, target)) << perturbation;
    const double a_norm = nearly.transpose().cwiseQuotient(M.cwiseSqrt()).norm();
    const Eigen::VectorXd dz = (WrenchOf(cascade) - F0).cwiseQuotient(M.cwiseSqrt());
    EXPECT_LE(dz.norm(), std::abs(residual) / (2 * damping * a_norm) * (1 + 1e-6)) << perturbation;
    EXPECT_TRUE(WrenchOf(cascade).allFinite());
    // The higher row is untouched.
    EXPECT_NEAR(cascade.Predict(l.J.row(0), l.drift(0)), l.target(0), 1e-4 * (1 + std::abs(l.target(0))));
  }
}

TEST(Hierarchy, SatisfiedInequalityRowsGetNothing) {
  std::mt19937 rng(47);
  const int dof = 8;
  const Eigen::VectorXd M = RandomInertia(dof, &rng);
  const Level high = RandomLevel(2, dof, &rng);
  const Level ineq = RandomLevel(3, dof, &rng);
  PriorityCascade cascade(dof, 3, HierarchyParams{});
  cascade.Start(M);
  AddLevel(&cascade, high);
  const Eigen::VectorXd F = WrenchOf(cascade);
  Eigen::VectorXd bound(3);
  for (int j = 0; j < 3; ++j) bound(j) = cascade.Predict(ineq.J.row(j), ineq.drift(j)) - 0.5;
  EXPECT_EQ(cascade.AddInequalityLevel(ineq.J, ineq.drift, bound, Eigen::VectorXi::Zero(3)), 0);
  EXPECT_EQ(WrenchOf(cascade), F);
  EXPECT_EQ(cascade.rank(), 2);
}

TEST(Hierarchy, ViolatedInequalityRowsReachTheirBoundsMinimally) {
  std::mt19937 rng(48);
  std::uniform_real_distribution<double> shortfall(0.2, 2.0);
  for (int trial = 0; trial < 20; ++trial) {
    const int dof = 8, m = 1 + trial % 3;
    const Eigen::VectorXd M = RandomInertia(dof, &rng);
    const Level high = RandomLevel(2, dof, &rng);
    const Level ineq = RandomLevel(m, dof, &rng);
    // A small damping, so that the regularisation's shortfall on rows at their bound stays below the tolerance.
    PriorityCascade cascade(dof, 3, Params(1e-4));
    cascade.Start(M);
    AddLevel(&cascade, high);
    const Eigen::VectorXd z0 = WrenchOf(cascade).cwiseQuotient(M.cwiseSqrt());
    Eigen::VectorXd bound(m), residual(m);
    for (int j = 0; j < m; ++j) {
      bound(j) = cascade.Predict(ineq.J.row(j), ineq.drift(j)) + shortfall(rng);
    }
    // Independent reference: the rows in z coordinates projected off the higher rows, and the exact small QP.
    const Eigen::VectorXd inv_sqrt = M.cwiseSqrt().cwiseInverse();
    const Eigen::MatrixXd A_high = high.J * inv_sqrt.asDiagonal();
    const Eigen::MatrixXd N = Eigen::MatrixXd::Identity(dof, dof) -
                              A_high.transpose() * (A_high * A_high.transpose()).ldlt().solve(A_high);
    Eigen::MatrixXd P(dof, m);
    for (int j = 0; j < m; ++j) {
      const Eigen::VectorXd a = ineq.J.row(j).transpose().cwiseProduct(inv_sqrt);
      P.col(j) = N * a;
      residual(j) = bound(j) - ineq.drift(j) - a.dot(z0);
    }
    const Eigen::VectorXd step = SolveSmallQp(P, residual);
    ASSERT_EQ(step.size(), dof);

    const std::vector<double> high_before = Predictions(cascade, high);
    const int at_bound = cascade.AddInequalityLevel(ineq.J, ineq.drift, bound, Eigen::VectorXi::Zero(m));
    EXPECT_GE(at_bound, 1);
    for (int j = 0; j < m; ++j) {
      EXPECT_GE(cascade.Predict(ineq.J.row(j), ineq.drift(j)), bound(j) - 1e-6 * (1 + std::abs(bound(j))));
    }
    const Eigen::VectorXd dz = WrenchOf(cascade).cwiseQuotient(M.cwiseSqrt()) - z0;
    EXPECT_LT((dz - step).norm(), 1e-5 * (1 + step.norm())) << "trial " << trial;
    const std::vector<double> high_after = Predictions(cascade, high);
    for (size_t r = 0; r < high_before.size(); ++r) EXPECT_NEAR(high_after[r], high_before[r], 1e-9);
  }
}

TEST(Hierarchy, DependentInequalityRowsAreBothMet) {
  // The same row twice with bounds 1 and 2 (and a third, a multiple): consistent, so all end satisfied.
  std::mt19937 rng(49);
  const int dof = 5;
  const Eigen::VectorXd M = RandomInertia(dof, &rng);
  const Level l = RandomLevel(1, dof, &rng);
  Eigen::MatrixXd J(3, dof);
  J.row(0) = l.J.row(0);
  J.row(1) = l.J.row(0);
  J.row(2) = 2.0 * l.J.row(0);
  const Eigen::VectorXd drift = Eigen::VectorXd::Zero(3);
  const Eigen::Vector3d bound(1.0, 2.0, 3.0);  // the third asks J x >= 1.5: implied by the second
  PriorityCascade cascade(dof, 3, Params(1e-4));
  cascade.Start(M);
  cascade.AddInequalityLevel(J, drift, bound, Eigen::VectorXi::Zero(3));
  for (int j = 0; j < 3; ++j) EXPECT_GE(cascade.Predict(J.row(j), 0.0), bound(j) - 1e-5) << j;
  EXPECT_NEAR(cascade.Predict(J.row(1), 0.0), 2.0, 1e-5);  // and no more than needed
  EXPECT_EQ(cascade.rank(), 1);                              // one direction for the three rows
}

void CheckConflictingRowsShare(double damping) {
  // J x >= 1 and -J x >= 0.5 cannot both hold. Sharing: each row falls short by about the same amount (the
  // regularised optimum is J x ~ 0.25, both 0.75 short), instead of one being met and the other dropped.
  std::mt19937 rng(50);
  const int dof = 5;
  const Eigen::VectorXd M = RandomInertia(dof, &rng);
  const Level l = RandomLevel(1, dof, &rng);
  Eigen::MatrixXd J(2, dof);
  J.row(0) = l.J.row(0);
  J.row(1) = -l.J.row(0);
  const Eigen::Vector2d bound(1.0, 0.5);
  PriorityCascade cascade(dof, 2, Params(damping));
  cascade.Start(M);
  cascade.AddInequalityLevel(J, Eigen::VectorXd::Zero(2), bound, Eigen::VectorXi::Zero(2));
  const double short0 = bound(0) - cascade.Predict(J.row(0), 0.0);
  const double short1 = bound(1) - cascade.Predict(J.row(1), 0.0);
  EXPECT_GT(short0, 0.1) << "damping " << damping;
  EXPECT_GT(short1, 0.1) << "damping " << damping;
  EXPECT_NEAR(short0, short1, 0.1 * (short0 + short1)) << "damping " << damping;
  EXPECT_TRUE(WrenchOf(cascade).allFinite());
}

// 0.1: the shipped scenes' (and now the default) damping; 1e-3: the earlier default, any damping >= 0 is valid config.
TEST(Hierarchy, ConflictingInequalityRowsShareWithDamping0p1) { CheckConflictingRowsShare(0.1); }
TEST(Hierarchy, ConflictingInequalityRowsShareWithDamping1em3) { CheckConflictingRowsShare(1e-3); }

TEST(Hierarchy, LockedRowsKeepTheirAcceleration) {
  std::mt19937 rng(51);
  const int dof = 8;
  const Eigen::VectorXd M = RandomInertia(dof, &rng);
  const Level ineq = RandomLevel(3, dof, &rng);
  const Eigen::VectorXd bound = Eigen::VectorXd::Constant(3, -100.0);  // all satisfied at qddot = 0
  for (int locked = 0; locked < 2; ++locked) {
    PriorityCascade cascade(dof, 3, HierarchyParams{});
    cascade.Start(M);
    cascade.AddInequalityLevel(ineq.J, ineq.drift, bound, Eigen::VectorXi::Constant(3, locked));
    EXPECT_EQ(cascade.rank(), locked ? 3 : 0);
    const std::vector<double> before = Predictions(cascade, ineq);
    AddLevel(&cascade, RandomLevel(2, dof, &rng));
    const Level identity = RandomLevel(dof, dof, &rng);
    cascade.AddIdentityLevel(identity.target, identity.drift);
    const std::vector<double> after = Predictions(cascade, ineq);
    double moved = 0;
    for (int j = 0; j < 3; ++j) moved = std::max(moved, std::abs(after[j] - before[j]));
    if (locked) {
      EXPECT_LT(moved, 1e-9);
    } else {
      EXPECT_GT(moved, 1e-3);  // unlocked satisfied rows are free: lower levels move them
    }
  }
}

TEST(Hierarchy, PredictIsJacobianTimesAccelerationPlusDrift) {
  std::mt19937 rng(52);
  const int dof = 9;
  const Eigen::VectorXd M = RandomInertia(dof, &rng);
  PriorityCascade cascade(dof, 2, HierarchyParams{});
  cascade.Start(M);
  AddLevel(&cascade, RandomLevel(2, dof, &rng));
  const Level ineq = RandomLevel(2, dof, &rng);
  cascade.AddInequalityLevel(ineq.J, ineq.drift, ineq.target, Eigen::VectorXi::Zero(2));
  AddLevel(&cascade, RandomLevel(2, dof, &rng));
  const Eigen::VectorXd qddot = AccelerationOf(cascade);
  const Level probe = RandomLevel(10, dof, &rng);
  for (int r = 0; r < 10; ++r) {
    EXPECT_NEAR(cascade.Predict(probe.J.row(r), probe.drift(r)), probe.J.row(r).dot(qddot) + probe.drift(r), 1e-12);
  }
  // Wrench and acceleration are related by the inertia.
  EXPECT_LT((WrenchOf(cascade) - M.cwiseProduct(qddot)).norm(), 1e-12 * (1 + qddot.norm()));
}

TEST(Hierarchy, RejectsBadSizes) {
  EXPECT_THROW(PriorityCascade(0, 0, HierarchyParams{}), std::invalid_argument);
  EXPECT_THROW(PriorityCascade(-3, 0, HierarchyParams{}), std::invalid_argument);
  EXPECT_THROW(PriorityCascade(3, -1, HierarchyParams{}), std::invalid_argument);
  EXPECT_THROW(PriorityCascade(3, 0, Params(1e-3, 0.0)), std::invalid_argument);
  EXPECT_THROW(PriorityCascade(3, 0, Params(-1.0)), std::invalid_argument);
  PriorityCascade cascade(3, 1, HierarchyParams{});
  EXPECT_THROW(cascade.Start(Eigen::VectorXd::Ones(4)), std::invalid_argument);
  EXPECT_THROW(cascade.Start(Eigen::VectorXd::Ones(2)), std::invalid_argument);
  EXPECT_THROW(cascade.Start(Eigen::Vector3d(1.0, 0.0, 1.0)), std::invalid_argument);
  EXPECT_THROW(cascade.Start(Eigen::Vector3d(1.0, -2.0, 1.0)), std::invalid_argument);
  EXPECT_NO_THROW(cascade.Start(Eigen::Vector3d(1.0, 2.0, 1.0)));
  // More inequality rows than reserved.
  EXPECT_THROW(cascade.AddInequalityLevel(Eigen::MatrixXd::Identity(2, 3), Eigen::VectorXd::Zero(2),
                                          Eigen::VectorXd::Zero(2), Eigen::VectorXi::Zero(2)),
               std::invalid_argument);
}

}  // namespace
}  // namespace caging
