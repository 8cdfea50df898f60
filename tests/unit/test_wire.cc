// The team samples on the wire (services/dds/wire.h): what the environment measures comes out of the message as
// it went in, every robot's part where that robot takes it, and a sample that cannot be used says why.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "wire.h"

namespace caging {
namespace {

// Three robots, two obstacles: every number distinct, robot 1's second obstacle a flat face.
ProximityTable SomeProximities() {
  ProximityTable table;
  table.Resize(3, 2);
  for (int i = 0; i < 3; ++i) {
    for (int k = 0; k < 2; ++k) {
      Proximity& p = table.at(i, k);
      p.distance_m = 0.1 * i + 0.01 * k;
      p.nearest_point = Eigen::Vector2d(i + 0.5, k - 0.25);
      p.normal = Eigen::Vector2d(std::cos(i + k), std::sin(i + k));
      p.radius_of_curvature_m = 0.3 + i + k;
    }
  }
  table.at(1, 1).radius_of_curvature_m = std::numeric_limits<double>::infinity();
  return table;
}

Eigen::VectorXd SomeContactForces() {
  Eigen::VectorXd f(9);
  f << 1, 2, 0, 3, 4, 0, 5, 6, 0;
  return f;
}

TEST(TeamMeasurement, EveryRobotsProximitiesAndContactForceComeBackAsTheyWent) {
  const ProximityTable sent = SomeProximities();
  const msg::TeamMeasurement m = wire::ToMessage(7, sent, SomeContactForces(), {10, 11, 12}, 2);
  ASSERT_EQ(wire::WhatIsWrong(m, 3, 2), nullptr);
  EXPECT_EQ(m.tick(), 7u);
  EXPECT_EQ(m.term(), 2u);
  EXPECT_EQ(m.state_ticks()[1], 11u);
  ProximityTable got;
  got.Resize(3, 2);
  Eigen::VectorXd contact = Eigen::VectorXd::Constant(9, 99.0);
  wire::FromMessage(m, &got, &contact);
  for (int i = 0; i < 3; ++i) {
    for (int k = 0; k < 2; ++k) {
      EXPECT_EQ(got.at(i, k).distance_m, sent.at(i, k).distance_m) << i << "," << k;
      EXPECT_EQ(got.at(i, k).nearest_point, sent.at(i, k).nearest_point) << i << "," << k;
      EXPECT_EQ(got.at(i, k).normal, sent.at(i, k).normal) << i << "," << k;
      EXPECT_EQ(got.at(i, k).radius_of_curvature_m, sent.at(i, k).radius_of_curvature_m) << i << "," << k;
    }
  }
  EXPECT_EQ(contact, SomeContactForces());
  EXPECT_EQ(wire::ContactForceOn(m, 2), Eigen::Vector2d(5, 6));
}

TEST(TeamMeasurement, ASampleForAnotherTeamOrWithANumberNotFiniteIsRefusedSayingWhy) {
  const msg::TeamMeasurement good = wire::ToMessage(0, SomeProximities(), SomeContactForces(), {0, 0, 0}, 1);
  EXPECT_STREQ(wire::WhatIsWrong(good, 4, 2), "for a team of another size");
  EXPECT_STREQ(wire::WhatIsWrong(good, 3, 3), "for a team of another size");
  msg::TeamMeasurement short_ticks = good;
  short_ticks.state_ticks().pop_back();
  EXPECT_STREQ(wire::WhatIsWrong(short_ticks, 3, 2), "for a team of another size");
  msg::TeamMeasurement nan_normal = good;
  nan_normal.proximities()[5].normal()[1] = std::nan("");
  EXPECT_STREQ(wire::WhatIsWrong(nan_normal, 3, 2), "not finite");
  msg::TeamMeasurement infinite_force = good;
  infinite_force.contact_force()[3] = std::numeric_limits<double>::infinity();
  EXPECT_STREQ(wire::WhatIsWrong(infinite_force, 3, 2), "not finite");
}

TEST(TeamCommand, ACommandForAnotherTeamOrWithATorqueNotFiniteIsRefusedSayingWhy) {
  msg::TeamCommand c;
  c.wheel_torques(std::vector<double>(6, 0.5));
  c.state_stamps_ns({1, 2});
  EXPECT_EQ(wire::WhatIsWrong(c, 2), nullptr);
  EXPECT_STREQ(wire::WhatIsWrong(c, 3), "for a team of another size");
  c.state_stamps_ns({1});
  EXPECT_STREQ(wire::WhatIsWrong(c, 2), "for a team of another size");
  c.state_stamps_ns({1, 2});
  c.wheel_torques()[4] = -std::numeric_limits<double>::infinity();  // robot 1's, the other robot's for robot 0
  EXPECT_STREQ(wire::WhatIsWrong(c, 2), "not finite");
}

}  // namespace
}  // namespace caging
