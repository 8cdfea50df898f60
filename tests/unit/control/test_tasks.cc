// Unit tests of the tasks (tasks.h): every Jacobian against a finite difference of the error, every Jdot against a
// finite difference of J along xidot, at random seeded states of 3 and 5 robots; errors and activations against
// values computed independently here.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <memory>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "caging/model/obstacles.h"
#include "caging/model/robot_model.h"
#include "caging/control/tasks.h"
#include "caging/model/team_state.h"

namespace caging {
namespace {

constexpr double kStep = 1e-6;

struct Rows {
  int count = 0;
  Eigen::MatrixXd J, Jdot;
  Eigen::VectorXd e, activation;
  Eigen::VectorXi robot, partner;
};

// The obstacles a context's proximities come from: Evaluate queries them at the state it evaluates, as the
// environment does for every state, so that finite differences see the proximities move with the robots.
struct ObstacleContext {
  const ObstacleField* field = nullptr;
};
thread_local ObstacleContext current_obstacles;

class UseObstacles {
 public:
  explicit UseObstacles(const ObstacleField& field) { current_obstacles.field = &field; }
  ~UseObstacles() { current_obstacles.field = nullptr; }
};

Rows Evaluate(const Task& task, const TeamState& s, const TaskContext& given, double min_activation = 0.0) {
  TaskContext ctx = given;
  ProximityTable table;
  if (current_obstacles.field) {
    table.Resize(s.robots(), current_obstacles.field->size());
    current_obstacles.field->QueryAll(s, &table);
    ctx.proximity = &table;
  }
  TaskRows rows;
  rows.Reserve(task.MaxRows(s.robots(), ctx), 3 * s.robots());
  task.Evaluate(s, ctx, min_activation, &rows);
  Rows out;
  out.count = rows.count;
  out.J = rows.J.topRows(rows.count);
  out.Jdot = rows.Jdot.topRows(rows.count);
  out.e = rows.e.head(rows.count);
  out.activation = rows.activation.head(rows.count);
  out.robot = rows.robot.head(rows.count);
  out.partner = rows.partner.head(rows.count);
  return out;
}

// J against (e(xi + h e_k) - e(xi - h e_k)) / 2h, column by column; Jdot against (J(xi + h xidot) - J(xi - h xidot))/2h.
void ExpectDerivatives(const Task& task, const TeamState& s, const TaskContext& ctx, const std::string& label) {
  const Rows at = Evaluate(task, s, ctx);
  ASSERT_GT(at.count, 0) << label;
  const int dof = static_cast<int>(s.q.size());
  Eigen::MatrixXd J_fd(at.count, dof);
  for (int k = 0; k < dof; ++k) {
    TeamState plus = s, minus = s;
    plus.q(k) += kStep;
    minus.q(k) -= kStep;
    const Rows p = Evaluate(task, plus, ctx), m = Evaluate(task, minus, ctx);
    ASSERT_EQ(p.count, at.count) << label;
    ASSERT_EQ(m.count, at.count) << label;
    J_fd.col(k) = (p.e - m.e) / (2 * kStep);
  }
  const double J_err = (at.J - J_fd).cwiseAbs().maxCoeff();
  EXPECT_LT(J_err, 1e-6 * (1 + at.J.cwiseAbs().maxCoeff())) << label << ": J\n" << at.J << "\nfd\n" << J_fd;

  TeamState plus = s, minus = s;
  plus.q += kStep * s.qdot;
  minus.q -= kStep * s.qdot;
  const Rows p = Evaluate(task, plus, ctx), m = Evaluate(task, minus, ctx);
  ASSERT_EQ(p.count, at.count) << label;
  ASSERT_EQ(m.count, at.count) << label;
  const Eigen::MatrixXd Jdot_fd = (p.J - m.J) / (2 * kStep);
  const double Jdot_err = (at.Jdot - Jdot_fd).cwiseAbs().maxCoeff();
  EXPECT_LT(Jdot_err, 1e-6 * (1 + at.Jdot.cwiseAbs().maxCoeff())) << label << ": Jdot\n"
                                                                  << at.Jdot << "\nfd\n" << Jdot_fd;
}

ObstacleSpec Cylinder(Eigen::Vector2d c, double r) {
  ObstacleSpec s;
  s.name = "cylinder";
  s.kind = ObstacleSpec::Kind::kCylinder;
  s.cylinder = CylinderShape{c, r};
  return s;
}

ObstacleSpec Box(Eigen::Vector2d c, double hx, double hy, double yaw) {
  ObstacleSpec s;
  s.name = "box";
  s.kind = ObstacleSpec::Kind::kBox;
  s.box = BoxShape{c, hx, hy, yaw};
  return s;
}

std::vector<ObstacleSpec> Cylinders() { return {Cylinder({-3.0, 3.0}, 1.0), Cylinder({3.5, -3.0}, 0.8)}; }
std::vector<ObstacleSpec> Boxes() { return {Box({3.0, 3.0}, 1.0, 0.5, 0.4), Box({-3.0, -3.0}, 0.6, 1.2, -1.0)}; }
std::vector<ObstacleSpec> Mixed() {
  std::vector<ObstacleSpec> all = Cylinders();
  for (const ObstacleSpec& b : Boxes()) all.push_back(b);
  return all;
}

const Eigen::Vector2d kObject(0.3, -0.2);
constexpr double kObjectRadius = 1.0;

// The signed distance from p to a shape, written out independently of FCL (outside points only for boxes).
double ShapeDistance(const ObstacleSpec& s, const Eigen::Vector2d& p) {
  if (s.kind == ObstacleSpec::Kind::kCylinder) return (p - s.cylinder.center).norm() - s.cylinder.radius_m;
  const double c = std::cos(s.box.yaw_rad), sn = std::sin(s.box.yaw_rad);
  const Eigen::Vector2d d = p - s.box.center;
  const double lx = c * d.x() + sn * d.y(), ly = -sn * d.x() + c * d.y();
  const double ox = std::max(std::abs(lx) - s.box.half_x_m, 0.0), oy = std::max(std::abs(ly) - s.box.half_y_m, 0.0);
  return std::hypot(ox, oy);
}

// Far enough from the region boundaries of a box (face/corner) that a finite difference does not straddle one.
bool AwayFromBoxRegionBoundaries(const ObstacleSpec& s, const Eigen::Vector2d& p) {
  if (s.kind != ObstacleSpec::Kind::kBox) return true;
  const double c = std::cos(s.box.yaw_rad), sn = std::sin(s.box.yaw_rad);
  const Eigen::Vector2d d = p - s.box.center;
  const double lx = c * d.x() + sn * d.y(), ly = -sn * d.x() + c * d.y();
  return std::abs(std::abs(lx) - s.box.half_x_m) > 0.05 && std::abs(std::abs(ly) - s.box.half_y_m) > 0.05;
}

// A random state of n robots: positions in [-6, 6]^2, apart from each other, outside every obstacle and the object
// by a margin, headings anywhere in [-10, 10] (so wrapping matters), random velocities and turn rates.
TeamState RandomState(int n, const std::vector<ObstacleSpec>& obstacles, std::mt19937* rng) {
  std::uniform_real_distribution<double> pos(-6, 6), heading(-10, 10), vel(-1, 1), turn(-2, 2);
  TeamState s(n);
  for (int i = 0; i < n; ++i) {
    for (int attempt = 0;; ++attempt) {
      const Eigen::Vector2d p(pos(*rng), pos(*rng));
      bool ok = (p - kObject).norm() > kObjectRadius + 0.2;
      for (int j = 0; j < i && ok; ++j) ok = (p - s.position(j)).norm() > 0.5;
      for (const ObstacleSpec& o : obstacles) ok = ok && ShapeDistance(o, p) > 0.2 && AwayFromBoxRegionBoundaries(o, p);
      if (ok) {
        s.q.segment<2>(3 * i) = p;
        break;
      }
    }
    s.q(3 * i + 2) = heading(*rng);
    s.qdot.segment<3>(3 * i) = Eigen::Vector3d(vel(*rng), vel(*rng), turn(*rng));
  }
  return s;
}

InequalityParams Ineq(double d_m, double d_f, double gamma) { return InequalityParams{d_m, d_f, gamma}; }
const Gains kGains{4.0, 3.0, 1.0};

class TaskDerivatives : public ::testing::TestWithParam<int> {};

TEST_P(TaskDerivatives, CircleFormation) {
  const int n = GetParam();
  std::mt19937 rng(100 + n);
  const CircleFormationTask task(2.5, kGains);
  TaskContext ctx;
  ctx.object_position = kObject;
  for (int trial = 0; trial < 5; ++trial) {
    const TeamState s = RandomState(n, {}, &rng);
    ExpectDerivatives(task, s, ctx, "circle n=" + std::to_string(n));
    const Rows r = Evaluate(task, s, ctx);
    ASSERT_EQ(r.count, n);
    for (int i = 0; i < n; ++i) {
      EXPECT_NEAR(r.e(i), 0.5 * ((s.position(i) - kObject).squaredNorm() - 6.25), 1e-12);
      EXPECT_EQ(r.robot(i), i);
      EXPECT_EQ(r.activation(i), 1.0);
    }
  }
}

TEST_P(TaskDerivatives, IndividualRegulation) {
  const int n = GetParam();
  std::mt19937 rng(200 + n);
  std::uniform_real_distribution<double> uniform(-1, 1), offset(-M_PI + 0.3, M_PI - 0.3);
  IndividualRegulationTask task(kGains);
  TaskContext ctx;
  for (int trial = 0; trial < 5; ++trial) {
    const TeamState s = RandomState(n, {}, &rng);
    Eigen::VectorXd targets(3 * n), expected_error(3 * n);
    for (int i = 0; i < n; ++i) {
      targets.segment<2>(3 * i) = s.position(i) + Eigen::Vector2d(3 * uniform(rng), 3 * uniform(rng));
      // Heading target: the wrapped error is `delta`, away from the wrap boundary; the target itself is several
      // turns away so that an unwrapped difference would be wrong.
      const double delta = offset(rng);
      const int turns = static_cast<int>(std::round(3 * uniform(rng)));
      targets(3 * i + 2) = s.heading(i) - delta + 2 * M_PI * turns;
      expected_error.segment<2>(3 * i) = s.position(i) - targets.segment<2>(3 * i);
      expected_error(3 * i + 2) = delta;
    }
    task.set_targets(targets);
    ExpectDerivatives(task, s, ctx, "regulation n=" + std::to_string(n));
    const Rows r = Evaluate(task, s, ctx);
    ASSERT_EQ(r.count, 3 * n);
    EXPECT_LT((r.e - expected_error).cwiseAbs().maxCoeff(), 1e-9);
    EXPECT_LT((r.J - Eigen::MatrixXd::Identity(3 * n, 3 * n)).cwiseAbs().maxCoeff(), 1e-15);
    EXPECT_EQ(r.Jdot.cwiseAbs().maxCoeff(), 0.0);
  }
}

TEST_P(TaskDerivatives, CooperativeRegulation) {
  const int n = GetParam();
  std::mt19937 rng(300 + n);
  const Eigen::Vector2d goal(4.0, -1.5);
  const CooperativeRegulationTask task(goal, kGains);
  TaskContext ctx;
  for (int trial = 0; trial < 5; ++trial) {
    const TeamState s = RandomState(n, {}, &rng);
    ExpectDerivatives(task, s, ctx, "cooperative n=" + std::to_string(n));
    const Rows r = Evaluate(task, s, ctx);
    ASSERT_EQ(r.count, 2);
    Eigen::Vector2d centroid = Eigen::Vector2d::Zero();
    for (int i = 0; i < n; ++i) centroid += s.position(i) / n;
    EXPECT_LT((r.e - (centroid - goal)).norm(), 1e-12);
    // The 1/n the paper omits.
    EXPECT_NEAR(r.J(0, 0), 1.0 / n, 1e-15);
    EXPECT_NEAR(r.J(1, 3 * (n - 1) + 1), 1.0 / n, 1e-15);
  }
}

// One obstacle-avoidance configuration: which obstacles and whether the object row is present.
void CheckObstacleAvoidance(int n, const std::vector<ObstacleSpec>& specs, bool with_object, unsigned seed,
                            const std::string& label) {
  std::mt19937 rng(seed);
  const ObstacleField field(specs, 1.0);
  const InequalityParams params = Ineq(0.3, 0.6, -15);
  const std::optional<InequalityParams> object =
      with_object ? std::optional<InequalityParams>(Ineq(0.1, 0.2, -15)) : std::nullopt;
  const ObstacleAvoidanceTask task(params, kGains, object);
  const UseObstacles use(field);
  TaskContext ctx;
  ctx.object_position = kObject;
  ctx.object_radius_m = kObjectRadius;
  const int per_robot = static_cast<int>(specs.size()) + (with_object ? 1 : 0);
  ProximityTable sizes;
  sizes.Resize(n, field.size());
  TaskContext sized = ctx;
  sized.proximity = &sizes;
  EXPECT_EQ(task.MaxRows(n, sized), n * per_robot);
  for (int trial = 0; trial < 5; ++trial) {
    const TeamState s = RandomState(n, specs, &rng);
    ExpectDerivatives(task, s, ctx, label + " n=" + std::to_string(n));
    const Rows r = Evaluate(task, s, ctx);
    ASSERT_EQ(r.count, n * per_robot);  // min_activation 0: every row, in order robot-major
    for (int i = 0; i < n; ++i) {
      for (int k = 0; k < per_robot; ++k) {
        const int row = i * per_robot + k;
        const bool is_object = k == static_cast<int>(specs.size());
        const double d = is_object ? (s.position(i) - kObject).norm() - kObjectRadius : ShapeDistance(specs[k], s.position(i));
        const InequalityParams& p = is_object ? *object : params;
        EXPECT_EQ(r.robot(row), i);
        EXPECT_NEAR(r.e(row), d - p.min_distance_m, 1e-9) << label << " row " << row;
        EXPECT_NEAR(r.activation(row), 0.5 + 0.5 * std::tanh(p.gamma_per_m * (d - p.activation_distance_m)), 1e-9);
      }
    }
  }
}

TEST_P(TaskDerivatives, ObstacleAvoidanceCylinders) {
  CheckObstacleAvoidance(GetParam(), Cylinders(), false, 400 + GetParam(), "obstacle cylinders");
}
TEST_P(TaskDerivatives, ObstacleAvoidanceBoxes) {
  CheckObstacleAvoidance(GetParam(), Boxes(), false, 500 + GetParam(), "obstacle boxes");
}
TEST_P(TaskDerivatives, ObstacleAvoidanceMixedWithObjectRow) {
  CheckObstacleAvoidance(GetParam(), Mixed(), true, 600 + GetParam(), "obstacle mixed+object");
}
TEST_P(TaskDerivatives, ObstacleAvoidanceObjectRowOnly) {
  CheckObstacleAvoidance(GetParam(), {}, true, 650 + GetParam(), "object only");
}

TEST_P(TaskDerivatives, CollisionAvoidance) {
  const int n = GetParam();
  std::mt19937 rng(700 + n);
  const InequalityParams params = Ineq(0.6, 0.9, -15);
  const CollisionAvoidanceTask task(params, kGains);
  TaskContext ctx;
  for (int trial = 0; trial < 5; ++trial) {
    const TeamState s = RandomState(n, {}, &rng);
    ExpectDerivatives(task, s, ctx, "collision n=" + std::to_string(n));
    const Rows r = Evaluate(task, s, ctx);
    ASSERT_EQ(r.count, n * (n - 1) / 2);
    int row = 0;
    for (int i = 0; i < n; ++i) {
      for (int j = i + 1; j < n; ++j, ++row) {
        const double d = (s.position(i) - s.position(j)).norm();
        EXPECT_EQ(r.robot(row), i);
        EXPECT_EQ(r.partner(row), j);
        EXPECT_NEAR(r.e(row), d - 0.6, 1e-12);
        EXPECT_NEAR(r.activation(row), 0.5 + 0.5 * std::tanh(-15 * (d - 0.9)), 1e-12);
      }
    }
  }
}

TEST_P(TaskDerivatives, PermissibleRegion) {
  const int n = GetParam();
  std::mt19937 rng(800 + n);
  const InequalityParams params = Ineq(0.0, 0.1, -30);
  const PermissibleRegionTask task(2.5, params, kGains);
  TaskContext ctx;
  for (int trial = 0; trial < 5; ++trial) {
    const TeamState s = RandomState(n, {}, &rng);
    ExpectDerivatives(task, s, ctx, "permissible n=" + std::to_string(n));
    const Rows r = Evaluate(task, s, ctx);
    ASSERT_EQ(r.count, n);
    Eigen::Vector2d centroid = Eigen::Vector2d::Zero();
    for (int i = 0; i < n; ++i) centroid += s.position(i) / n;
    for (int i = 0; i < n; ++i) {
      const double d = 2.5 - (s.position(i) - centroid).norm();
      EXPECT_NEAR(r.e(i), d, 1e-12);
      EXPECT_NEAR(r.activation(i), 0.5 + 0.5 * std::tanh(-30 * (d - 0.1)), 1e-12);
    }
  }
}

TEST_P(TaskDerivatives, Damping) {
  // The damping level acts on xidot only (kp = 0): its error is identically zero and its J = I is the Jacobian of
  // the coordinates it damps, not of e. So J is checked against the finite difference of xi itself, and
  // J xidot must be xidot (the reference is u = -kd J xidot = -kd xidot).
  const int n = GetParam();
  std::mt19937 rng(900 + n);
  const DampingTask task(2.0);
  TaskContext ctx;
  const TeamState s = RandomState(n, {}, &rng);
  const Rows r = Evaluate(task, s, ctx);
  ASSERT_EQ(r.count, 3 * n);
  Eigen::MatrixXd J_fd(3 * n, 3 * n);
  for (int k = 0; k < 3 * n; ++k) {
    TeamState plus = s, minus = s;
    plus.q(k) += kStep;
    minus.q(k) -= kStep;
    J_fd.col(k) = (plus.q - minus.q) / (2 * kStep);
  }
  EXPECT_LT((r.J - J_fd).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_LT((r.J * s.qdot - s.qdot).cwiseAbs().maxCoeff(), 1e-15);
  TeamState plus = s, minus = s;
  plus.q += kStep * s.qdot;
  minus.q -= kStep * s.qdot;
  EXPECT_LT((r.Jdot - (Evaluate(task, plus, ctx).J - Evaluate(task, minus, ctx).J) / (2 * kStep)).cwiseAbs().maxCoeff(),
            1e-12);
  EXPECT_EQ(r.e.cwiseAbs().maxCoeff(), 0.0);
  for (int k = 0; k < 3 * n; ++k) EXPECT_EQ(r.robot(k), k / 3);
  EXPECT_EQ(task.gains().kd, 2.0);
  EXPECT_EQ(task.gains().kp, 0.0);
  EXPECT_FALSE(task.in_phase_error());
  EXPECT_TRUE(task.identity_jacobian());
}

INSTANTIATE_TEST_SUITE_P(Robots, TaskDerivatives, ::testing::Values(3, 5));

TEST(Tasks, ActivationIsTanhProfile) {
  const InequalityParams p = Ineq(0.3, 0.6, -15);
  EXPECT_DOUBLE_EQ(p.Activation(0.6), 0.5);
  for (double d : {-0.5, 0.0, 0.2, 0.45, 0.6, 0.7, 1.0, 3.0}) {
    EXPECT_NEAR(p.Activation(d), 0.5 + 0.5 * std::tanh(-15 * (d - 0.6)), 1e-15);
  }
  // gamma < 0: ~1 closer than d_f, ~0 far away, decreasing in between.
  EXPECT_GT(p.Activation(0.0), 0.9999);
  EXPECT_LT(p.Activation(2.0), 1e-9);
  for (double d = -1; d < 3; d += 0.05) EXPECT_GE(p.Activation(d), p.Activation(d + 0.05));
}

TEST(Tasks, GainsReferenceIsPdWithinRateLimit) {
  const Gains g{4.0, 3.0, 1.0};
  // |(kp/kd) e| = 0.133 < 1: not limited.
  EXPECT_NEAR(g.Reference(0.1, 0.2), -3.0 * 0.2 - 4.0 * 0.1, 1e-15);
  EXPECT_NEAR(g.Reference(-0.5, 1.5), -3.0 * 1.5 + 4.0 * 0.5, 1e-14);
  std::mt19937 rng(31);
  std::uniform_real_distribution<double> e(-0.7, 0.7), edot(-5, 5);
  for (int trial = 0; trial < 100; ++trial) {
    const double x = e(rng), xd = edot(rng);
    EXPECT_NEAR(g.Reference(x, xd), -g.kd * xd - g.kp * x, 1e-12);
  }
  // Unlimited (max_error_rate 0): PD for any error.
  const Gains unlimited{4.0, 3.0, 0.0};
  EXPECT_NEAR(unlimited.Reference(100.0, 0.5), -1.5 - 400.0, 1e-12);
}

TEST(Tasks, GainsReferenceIsBoundedWhenRateLimited) {
  const Gains g{4.0, 3.0, 1.0};
  // e = 10: rate_ref = -(4/3) 10 clamps to -1, so u = -kd (edot + 1) whatever the size of e.
  EXPECT_NEAR(g.Reference(10.0, 0.2), -3.0 * (0.2 + 1.0), 1e-14);
  EXPECT_NEAR(g.Reference(1000.0, 0.2), g.Reference(10.0, 0.2), 1e-14);
  EXPECT_NEAR(g.Reference(-1000.0, 0.2), -3.0 * (0.2 - 1.0), 1e-14);
  for (double e : {-1e6, -50.0, -1.0, 0.0, 2.0, 1e6}) {
    for (double edot : {-2.0, 0.0, 0.7}) {
      EXPECT_LE(std::abs(g.Reference(e, edot)), g.kd * (std::abs(edot) + g.max_error_rate) + 1e-12);
    }
  }
}

TEST(Tasks, RowsBelowMinActivationAreLeftOut) {
  TeamState s(3);
  s.q << 0.0, 0.0, 0.0, 0.7, 0.0, 0.0, 10.0, 0.0, 0.0;
  const CollisionAvoidanceTask collision(Ineq(0.6, 0.9, -15), kGains);
  TaskContext ctx;
  const Rows all = Evaluate(collision, s, ctx, 0.0);
  ASSERT_EQ(all.count, 3);
  const Rows near = Evaluate(collision, s, ctx, 0.01);
  ASSERT_EQ(near.count, 1);  // only the pair 0.7 m apart is active
  EXPECT_EQ(near.robot(0), 0);
  EXPECT_EQ(near.partner(0), 1);
  EXPECT_NEAR(near.e(0), 0.1, 1e-12);
  EXPECT_GE(near.activation(0), 0.01);

  // Obstacle avoidance: robot 0 near the cylinder, robot 1 near the object, robot 2 far from both.
  const ObstacleField field({Cylinder({0.0, 5.0}, 1.0)}, 1.0);
  const UseObstacles use(field);
  TaskContext octx;
  octx.object_position = Eigen::Vector2d(10.0, -5.0);
  octx.object_radius_m = 1.0;
  TeamState t(3);
  t.q << 0.0, 3.5, 0.0, 10.0, -3.85, 0.0, 30.0, 30.0, 0.0;
  const ObstacleAvoidanceTask obstacle(Ineq(0.3, 0.6, -15), kGains, Ineq(0.1, 0.2, -15));
  EXPECT_EQ(Evaluate(obstacle, t, octx, 0.0).count, 6);
  const Rows kept = Evaluate(obstacle, t, octx, 0.01);
  ASSERT_EQ(kept.count, 2);
  EXPECT_EQ(kept.robot(0), 0);
  EXPECT_NEAR(kept.e(0), 0.5 - 0.3, 1e-9);
  EXPECT_EQ(kept.robot(1), 1);
  EXPECT_NEAR(kept.e(1), 0.15 - 0.1, 1e-12);

  // Permissible region: only the robot near the boundary.
  TeamState u(3);
  u.q << 2.45, 0.0, 0.0, -1.225, 1.0, 0.0, -1.225, -1.0, 0.0;  // centroid at the origin
  const PermissibleRegionTask permissible(2.5, Ineq(0.0, 0.1, -30), kGains);
  const Rows edge = Evaluate(permissible, u, ctx, 0.01);
  ASSERT_EQ(edge.count, 1);
  EXPECT_EQ(edge.robot(0), 0);
  EXPECT_NEAR(edge.e(0), 0.05, 1e-12);
}

}  // namespace
}  // namespace caging
