// The caging condition (docs/mathematics.md, "The caged object"): a disc of radius R is caged by n robots of
// radius r iff
//   (a) no robot overlaps it: |c - p_i| >= R + r (less the contact's allowed compression);
//   (b) no gap between angular neighbours lets it through: |p_i - p_{i+1}| < 2 (R + r);
//   (c) its centre lies strictly inside the robots' polygon: every angular gap seen from c is below pi.
// For a circle formation of radius rho this is (R + r) < rho < (R + r) / sin(pi / n) (strict on the left too: a
// formation touching the object could not move without pushing it).
#pragma once

#include <Eigen/Core>
#include <vector>

#include "caging/model/team_state.h"

namespace caging {

struct CageCheck {
  bool caged = false;
  bool no_overlap = false;     // (a)
  bool gaps_closed = false;    // (b)
  bool centre_inside = false;  // (c)
  double widest_gap_m = 0;     // max over neighbours of |p_i - p_{i+1}|
};

class CagingOracle {
 public:
  CagingOracle(double object_radius_m, double robot_radius_m, double overlap_tolerance_m, int robots);
  CageCheck Check(const Eigen::Vector2d& object, const TeamState& team);

 private:
  double object_radius_m_, robot_radius_m_, overlap_tolerance_m_;
  std::vector<std::pair<double, int>> by_angle_;  // scratch, reserved
};

// Whether a circle formation of radius rho around a disc of radius R cages it: (R + r) < rho < (R + r)/sin(pi/n).
bool CircleFormationCages(double rho, double object_radius, double robot_radius, int robots);

}  // namespace caging
