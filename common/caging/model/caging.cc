#include "caging/model/caging.h"

#include <algorithm>
#include <cmath>

namespace caging {

CagingOracle::CagingOracle(double object_radius_m, double robot_radius_m, double overlap_tolerance_m, int robots)
    : object_radius_m_(object_radius_m), robot_radius_m_(robot_radius_m), overlap_tolerance_m_(overlap_tolerance_m) {
  by_angle_.reserve(robots);
}

CageCheck CagingOracle::Check(const Eigen::Vector2d& object, const TeamState& team) {
  const int n = team.robots();
  const double contact_distance = object_radius_m_ + robot_radius_m_;
  CageCheck check;
  check.no_overlap = true;
  by_angle_.clear();
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector2d d = team.position(i) - object;
    if (d.norm() < contact_distance - overlap_tolerance_m_) check.no_overlap = false;
    by_angle_.emplace_back(std::atan2(d.y(), d.x()), i);
  }
  std::sort(by_angle_.begin(), by_angle_.end());
  check.gaps_closed = true;
  check.centre_inside = n >= 3;
  for (int k = 0; k < n; ++k) {
    const auto& [angle, i] = by_angle_[k];
    const auto& [next_angle, j] = by_angle_[(k + 1) % n];
    const double gap = (team.position(i) - team.position(j)).norm();
    check.widest_gap_m = std::max(check.widest_gap_m, gap);
    if (gap >= 2 * contact_distance) check.gaps_closed = false;
    const double angular_gap = k + 1 < n ? next_angle - angle : next_angle + 2 * M_PI - angle;
    if (angular_gap >= M_PI) check.centre_inside = false;
  }
  check.caged = check.no_overlap && check.gaps_closed && check.centre_inside;
  return check;
}

bool CircleFormationCages(double rho, double object_radius, double robot_radius, int robots) {
  const double contact = object_radius + robot_radius;
  return robots >= 3 && contact < rho && rho * std::sin(M_PI / robots) < contact;
}

}  // namespace caging
