// Unit tests of the caging oracle (caging.h) on hand-made layouts, and of the circle-formation band.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "caging/model/caging.h"
#include "caging/model/team_state.h"

namespace caging {
namespace {

constexpr double kRobotRadius = 0.2;

// Robots at the given angles (degrees) on a circle of radius rho about `centre`.
TeamState OnCircle(const Eigen::Vector2d& centre, double rho, const std::vector<double>& degrees) {
  TeamState s(static_cast<int>(degrees.size()));
  for (size_t i = 0; i < degrees.size(); ++i) {
    const double a = degrees[i] * M_PI / 180.0;
    s.q.segment<2>(3 * i) = centre + rho * Eigen::Vector2d(std::cos(a), std::sin(a));
    s.q(3 * i + 2) = 0.3 * i;
  }
  return s;
}

CageCheck Check(double R, const Eigen::Vector2d& object, const TeamState& team, double tolerance = 0.01) {
  CagingOracle oracle(R, kRobotRadius, tolerance, team.robots());
  return oracle.Check(object, team);
}

const Eigen::Vector2d kCentre(3.0, -2.0);

TEST(Caging, EquilateralTriangleCagesLargeDisc) {
  // Gap 2 * 2.5 sin(60 deg) = 4.33 < 2 (2.2 + 0.2) = 4.8; 2.5 > 2.4: no overlap.
  const TeamState team = OnCircle(kCentre, 2.5, {90, 210, 330});
  const CageCheck c = Check(2.2, kCentre, team);
  EXPECT_TRUE(c.caged);
  EXPECT_TRUE(c.no_overlap);
  EXPECT_TRUE(c.gaps_closed);
  EXPECT_TRUE(c.centre_inside);
  EXPECT_NEAR(c.widest_gap_m, 2 * 2.5 * std::sin(M_PI / 3), 1e-12);
}

TEST(Caging, SmallDiscEscapesThroughGap) {
  // 2 (1.9 + 0.2) = 4.2 < 4.33: the disc fits through.
  const TeamState team = OnCircle(kCentre, 2.5, {90, 210, 330});
  const CageCheck c = Check(1.9, kCentre, team);
  EXPECT_FALSE(c.caged);
  EXPECT_FALSE(c.gaps_closed);
  EXPECT_TRUE(c.no_overlap);
  EXPECT_TRUE(c.centre_inside);
}

TEST(Caging, OverlapIsDetectedBeyondTolerance) {
  TeamState team = OnCircle(kCentre, 2.5, {90, 210, 330});
  // Robot 1 pulled in to 2.3 from the centre: overlaps the disc (R + r = 2.4) by 0.1 > 0.01.
  team.q.segment<2>(3) = kCentre + 2.3 * Eigen::Vector2d(std::cos(210 * M_PI / 180), std::sin(210 * M_PI / 180));
  const CageCheck over = Check(2.2, kCentre, team);
  EXPECT_FALSE(over.no_overlap);
  EXPECT_FALSE(over.caged);
  // At 2.395: overlap 0.005, within the contact's allowed compression of 0.01.
  team.q.segment<2>(3) = kCentre + 2.395 * Eigen::Vector2d(std::cos(210 * M_PI / 180), std::sin(210 * M_PI / 180));
  const CageCheck touching = Check(2.2, kCentre, team);
  EXPECT_TRUE(touching.no_overlap);
  EXPECT_TRUE(touching.caged);
  // The same layout with no tolerance is an overlap.
  EXPECT_FALSE(Check(2.2, kCentre, team, 0.0).no_overlap);
}

TEST(Caging, AllRobotsOnOneSideLeaveCentreOutside) {
  const TeamState team = OnCircle(kCentre, 2.5, {0, 30, 60});
  const CageCheck c = Check(2.2, kCentre, team);
  EXPECT_FALSE(c.centre_inside);
  EXPECT_FALSE(c.caged);
  EXPECT_TRUE(c.no_overlap);
  // The centre on an edge of the polygon (robots at 0, 90, 180 degrees) is not strictly inside either.
  EXPECT_FALSE(Check(2.2, Eigen::Vector2d::Zero(), OnCircle(Eigen::Vector2d::Zero(), 2.5, {0, 90, 180})).centre_inside);
  // Just past the edge, it is.
  EXPECT_TRUE(Check(2.2, Eigen::Vector2d::Zero(), OnCircle(Eigen::Vector2d::Zero(), 2.5, {0, 90, 181})).centre_inside);
}

TEST(Caging, OrderOfRobotsDoesNotMatter) {
  // Robots listed out of angular order: the oracle sorts them; the widest gap is that of angular neighbours.
  const TeamState team = OnCircle(kCentre, 2.5, {330, 90, 210});
  const CageCheck c = Check(2.2, kCentre, team);
  EXPECT_TRUE(c.caged);
  EXPECT_NEAR(c.widest_gap_m, 2 * 2.5 * std::sin(M_PI / 3), 1e-12);
  // An uneven layout: neighbours at 0/100/230 degrees; the widest gap is the 130 degree one.
  const TeamState uneven = OnCircle(kCentre, 2.5, {230, 0, 100});
  EXPECT_NEAR(Check(2.2, kCentre, uneven).widest_gap_m, 2 * 2.5 * std::sin(130 * M_PI / 360), 1e-12);
}

TEST(Caging, FourRobots) {
  // Square gap rho sqrt(2) = 3.54: caged iff R + r > 1.77 (and R + r <= 2.5).
  const TeamState team = OnCircle(kCentre, 2.5, {10, 100, 190, 280});
  EXPECT_TRUE(Check(2.0, kCentre, team).caged);
  const CageCheck small = Check(1.5, kCentre, team);
  EXPECT_FALSE(small.caged);
  EXPECT_FALSE(small.gaps_closed);
  EXPECT_NEAR(small.widest_gap_m, 2.5 * std::sqrt(2.0), 1e-12);
  EXPECT_FALSE(Check(2.4, kCentre, team).no_overlap);
}

TEST(Caging, SixRobots) {
  // Hexagon gap = rho = 2.5: caged iff R + r > 1.25.
  const TeamState team = OnCircle(kCentre, 2.5, {0, 60, 120, 180, 240, 300});
  EXPECT_TRUE(Check(1.5, kCentre, team).caged);
  const CageCheck small = Check(1.0, kCentre, team);
  EXPECT_FALSE(small.caged);
  EXPECT_FALSE(small.gaps_closed);
  // Six robots bunched on one half: the centre is outside.
  EXPECT_FALSE(Check(1.5, kCentre, OnCircle(kCentre, 2.5, {0, 30, 60, 90, 120, 150})).centre_inside);
}

TEST(Caging, CircleFormationBand) {
  const double eps = 1e-9;
  for (int n : {3, 4, 6}) {
    for (double R : {1.9, 2.1, 2.25}) {
      const double contact = R + kRobotRadius;
      const double upper = contact / std::sin(M_PI / n);
      EXPECT_TRUE(CircleFormationCages(contact * (1 + eps), R, kRobotRadius, n)) << n << " " << R;
      EXPECT_FALSE(CircleFormationCages(contact * (1 - eps), R, kRobotRadius, n)) << n << " " << R;
      EXPECT_TRUE(CircleFormationCages(upper * (1 - eps), R, kRobotRadius, n)) << n << " " << R;
      EXPECT_FALSE(CircleFormationCages(upper * (1 + eps), R, kRobotRadius, n)) << n << " " << R;
    }
  }
  // The note's example: n = 3, rho = 2.5, r = 0.2 needs R in (1.965, 2.3).
  EXPECT_FALSE(CircleFormationCages(2.5, 1.96, kRobotRadius, 3));
  EXPECT_TRUE(CircleFormationCages(2.5, 1.97, kRobotRadius, 3));
  EXPECT_TRUE(CircleFormationCages(2.5, 2.29, kRobotRadius, 3));
  EXPECT_FALSE(CircleFormationCages(2.5, 2.31, kRobotRadius, 3));
  // Fewer than three robots never cage.
  EXPECT_FALSE(CircleFormationCages(2.5, 2.2, kRobotRadius, 2));
}

TEST(Caging, OracleAgreesWithBandOnCircleFormations) {
  std::mt19937 rng(61);
  std::uniform_real_distribution<double> rho_dist(1.5, 4.5), R_dist(0.8, 3.0), phase(0, 360);
  int caged = 0, not_caged = 0;
  for (int trial = 0; trial < 500; ++trial) {
    const int n = 3 + trial % 4;
    const double rho = rho_dist(rng), R = R_dist(rng);
    const double contact = R + kRobotRadius;
    // Stay clear of the band's ends, where round-off decides.
    if (std::abs(rho - contact) < 1e-6 || std::abs(rho * std::sin(M_PI / n) - contact) < 1e-6) continue;
    std::vector<double> degrees;
    const double start = phase(rng);
    for (int i = 0; i < n; ++i) degrees.push_back(start + 360.0 * i / n);
    const bool band = CircleFormationCages(rho, R, kRobotRadius, n);
    EXPECT_EQ(Check(R, kCentre, OnCircle(kCentre, rho, degrees), 0.0).caged, band) << n << " " << rho << " " << R;
    (band ? caged : not_caged)++;
  }
  EXPECT_GT(caged, 50);
  EXPECT_GT(not_caged, 50);
}

}  // namespace
}  // namespace caging
