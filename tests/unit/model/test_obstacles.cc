// Unit tests of the FCL-backed nearest-point queries (obstacles.h) against analytic geometry computed here.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <random>
#include <vector>

#include "caging/model/obstacles.h"

namespace caging {
namespace {

Eigen::Vector2d Rot(double yaw, const Eigen::Vector2d& v) {
  return Eigen::Vector2d(std::cos(yaw) * v.x() - std::sin(yaw) * v.y(), std::sin(yaw) * v.x() + std::cos(yaw) * v.y());
}

ObstacleSpec Cylinder(const std::string& name, Eigen::Vector2d c, double r) {
  ObstacleSpec s;
  s.name = name;
  s.kind = ObstacleSpec::Kind::kCylinder;
  s.cylinder = CylinderShape{c, r};
  return s;
}

ObstacleSpec Box(const std::string& name, Eigen::Vector2d c, double hx, double hy, double yaw) {
  ObstacleSpec s;
  s.name = name;
  s.kind = ObstacleSpec::Kind::kBox;
  s.box = BoxShape{c, hx, hy, yaw};
  return s;
}

// The box used throughout: centre (3, -1), half lengths 1.0 x 0.5, yawed by 0.3 rad. Points are given in its frame.
const Eigen::Vector2d kBoxCentre(3.0, -1.0);
constexpr double kBoxHx = 1.0, kBoxHy = 0.5, kBoxYaw = 0.3;
Eigen::Vector2d BoxPoint(double lx, double ly) { return kBoxCentre + Rot(kBoxYaw, Eigen::Vector2d(lx, ly)); }

ObstacleField MakeField() {
  return ObstacleField({Cylinder("cyl", Eigen::Vector2d(1.0, 2.0), 0.7), Box("box", kBoxCentre, kBoxHx, kBoxHy, kBoxYaw)},
                       1.0);
}

// Central difference of the queried normal along pdot.
Eigen::Vector2d NormalRateByDifference(const ObstacleField& field, int k, const Eigen::Vector2d& p,
                                       const Eigen::Vector2d& pdot, double h) {
  const Eigen::Vector2d plus = field.Query(k, p + h * pdot).normal;
  const Eigen::Vector2d minus = field.Query(k, p - h * pdot).normal;
  return (plus - minus) / (2 * h);
}

TEST(Obstacles, CylinderMatchesDisc) {
  const ObstacleField field = MakeField();
  const Eigen::Vector2d c(1.0, 2.0);
  const double R = 0.7;
  std::mt19937 rng(21);
  std::uniform_real_distribution<double> angle(-M_PI, M_PI), gap(0.01, 3.0);
  for (int trial = 0; trial < 200; ++trial) {
    const double a = angle(rng), d = gap(rng);
    const Eigen::Vector2d dir(std::cos(a), std::sin(a));
    const Eigen::Vector2d p = c + (R + d) * dir;
    const Proximity prox = field.Query(0, p);
    EXPECT_NEAR(prox.distance_m, d, 1e-9);
    EXPECT_LT((prox.nearest_point - (c + R * dir)).norm(), 1e-9);
    EXPECT_NEAR(prox.normal.norm(), 1.0, 1e-12);
    EXPECT_LT((prox.normal - dir).norm(), 1e-9);  // from the obstacle to the point
    EXPECT_DOUBLE_EQ(prox.radius_of_curvature_m, R);
  }
}

TEST(Obstacles, BoxFace) {
  const ObstacleField field = MakeField();
  // Local (0.2, 0.9): 0.4 above the +y face, well inside its x extent.
  const Proximity prox = field.Query(1, BoxPoint(0.2, 0.9));
  EXPECT_NEAR(prox.distance_m, 0.4, 1e-9);
  EXPECT_LT((prox.nearest_point - BoxPoint(0.2, 0.5)).norm(), 1e-9);
  EXPECT_LT((prox.normal - Rot(kBoxYaw, Eigen::Vector2d(0, 1))).norm(), 1e-9);
  EXPECT_TRUE(std::isinf(prox.radius_of_curvature_m));
  EXPECT_GT(prox.radius_of_curvature_m, 0);
  // The -x face: local (-1.6, -0.1), 0.6 away.
  const Proximity side = field.Query(1, BoxPoint(-1.6, -0.1));
  EXPECT_NEAR(side.distance_m, 0.6, 1e-9);
  EXPECT_LT((side.nearest_point - BoxPoint(-1.0, -0.1)).norm(), 1e-9);
  EXPECT_LT((side.normal - Rot(kBoxYaw, Eigen::Vector2d(-1, 0))).norm(), 1e-9);
  EXPECT_TRUE(std::isinf(side.radius_of_curvature_m));
}

TEST(Obstacles, BoxCorner) {
  const ObstacleField field = MakeField();
  // Local (1.3, 0.9): beyond the (+1, +0.5) corner by (0.3, 0.4), distance 0.5.
  const Proximity prox = field.Query(1, BoxPoint(1.3, 0.9));
  EXPECT_NEAR(prox.distance_m, 0.5, 1e-9);
  EXPECT_LT((prox.nearest_point - BoxPoint(1.0, 0.5)).norm(), 1e-9);
  EXPECT_LT((prox.normal - Rot(kBoxYaw, Eigen::Vector2d(0.6, 0.8))).norm(), 1e-9);
  EXPECT_DOUBLE_EQ(prox.radius_of_curvature_m, 0.0);
  // The opposite corner: local (-1.5, -1.7), offset (-0.5, -1.2), distance 1.3.
  const Proximity far = field.Query(1, BoxPoint(-1.5, -1.7));
  EXPECT_NEAR(far.distance_m, 1.3, 1e-9);
  EXPECT_LT((far.nearest_point - BoxPoint(-1.0, -0.5)).norm(), 1e-9);
  EXPECT_LT((far.normal - Rot(kBoxYaw, Eigen::Vector2d(-0.5, -1.2) / 1.3)).norm(), 1e-9);
  EXPECT_DOUBLE_EQ(far.radius_of_curvature_m, 0.0);
}

TEST(Obstacles, InsidePointsGiveNonPositiveDistanceAndOutwardNormal) {
  const ObstacleField field = MakeField();
  // Cylinder: 0.3 from the centre, 0.4 inside the surface.
  const Eigen::Vector2d dir = Eigen::Vector2d(0.6, -0.8);
  const Proximity in_cyl = field.Query(0, Eigen::Vector2d(1.0, 2.0) + 0.3 * dir);
  EXPECT_NEAR(in_cyl.distance_m, -0.4, 1e-12);
  EXPECT_LT((in_cyl.normal - dir).norm(), 1e-12);
  EXPECT_LT((in_cyl.nearest_point - (Eigen::Vector2d(1.0, 2.0) + 0.7 * dir)).norm(), 1e-12);
  // Box: local (0.7, 0.1) is 0.3 from the +x face and 0.4 from the +y face: the +x face is the nearest.
  const Proximity in_box = field.Query(1, BoxPoint(0.7, 0.1));
  EXPECT_NEAR(in_box.distance_m, -0.3, 1e-12);
  EXPECT_LT((in_box.normal - Rot(kBoxYaw, Eigen::Vector2d(1, 0))).norm(), 1e-12);
  EXPECT_LT((in_box.nearest_point - BoxPoint(1.0, 0.1)).norm(), 1e-12);
  // Local (-0.2, -0.35): the -y face is nearest (0.15).
  const Proximity low = field.Query(1, BoxPoint(-0.2, -0.35));
  EXPECT_NEAR(low.distance_m, -0.15, 1e-12);
  EXPECT_LT((low.normal - Rot(kBoxYaw, Eigen::Vector2d(0, -1))).norm(), 1e-12);
  // Random inside points: distance <= 0, unit normal pointing out (moving along it leaves the obstacle).
  std::mt19937 rng(22);
  std::uniform_real_distribution<double> ux(-0.99, 0.99);
  for (int trial = 0; trial < 100; ++trial) {
    const Eigen::Vector2d p = BoxPoint(ux(rng) * kBoxHx, ux(rng) * kBoxHy);
    const Proximity prox = field.Query(1, p);
    EXPECT_LE(prox.distance_m, 0);
    EXPECT_NEAR(prox.normal.norm(), 1.0, 1e-12);
    const Proximity outside = field.Query(1, prox.nearest_point + 0.1 * prox.normal);
    EXPECT_NEAR(outside.distance_m, 0.1, 1e-9);
  }
}

TEST(Obstacles, NormalRateMatchesFiniteDifference) {
  const ObstacleField field = MakeField();
  const double h = 1e-6;
  struct Case {
    const char* what;
    int k;
    Eigen::Vector2d p;
  };
  const std::vector<Case> cases = {
      {"cylinder", 0, Eigen::Vector2d(1.0, 2.0) + 1.3 * Eigen::Vector2d(std::cos(0.8), std::sin(0.8))},
      {"cylinder near", 0, Eigen::Vector2d(1.0, 2.0) + 0.75 * Eigen::Vector2d(std::cos(-2.0), std::sin(-2.0))},
      {"box face", 1, BoxPoint(0.2, 0.9)},
      {"box side face", 1, BoxPoint(-1.6, -0.1)},
      {"box corner", 1, BoxPoint(1.3, 0.9)},
      {"box far corner", 1, BoxPoint(-1.5, -1.7)},
  };
  std::mt19937 rng(23);
  std::normal_distribution<double> normal;
  for (const Case& c : cases) {
    for (int trial = 0; trial < 10; ++trial) {
      const Eigen::Vector2d pdot(normal(rng), normal(rng));
      const Proximity prox = field.Query(c.k, c.p);
      const Eigen::Vector2d rate = NormalRate(prox, pdot);
      const Eigen::Vector2d fd = NormalRateByDifference(field, c.k, c.p, pdot, h);
      EXPECT_LT((rate - fd).norm(), 1e-6 * (1 + fd.norm())) << c.what << " rate " << rate.transpose() << " fd "
                                                             << fd.transpose();
    }
  }
  // The analytic rate for the cylinder is (I - l l^T) pdot / |p - c| (the distance to the centre).
  const Eigen::Vector2d p = cases[0].p, pdot(0.3, -1.1);
  const Eigen::Vector2d l = (p - Eigen::Vector2d(1.0, 2.0)).normalized();
  const Eigen::Vector2d expected = (pdot - l * l.dot(pdot)) / 1.3;
  EXPECT_LT((NormalRate(field.Query(0, p), pdot) - expected).norm(), 1e-9);
}

TEST(Obstacles, ConstructorRejectsBadShapes) {
  EXPECT_THROW(ObstacleField({Cylinder("c", Eigen::Vector2d::Zero(), 0.0)}, 1.0), std::invalid_argument);
  EXPECT_THROW(ObstacleField({Box("b", Eigen::Vector2d::Zero(), 1.0, -0.5, 0.0)}, 1.0), std::invalid_argument);
  EXPECT_THROW(ObstacleField({}, 0.0), std::invalid_argument);
  EXPECT_NO_THROW(ObstacleField({}, 1.0));
}

}  // namespace
}  // namespace caging
