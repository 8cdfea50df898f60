// Obstacles as FCL convex shapes, and the nearest-point queries the avoidance tasks and the contacts need.
//
// The workspace is planar: every shape is extruded to a prism of the scene's height and queried with a point at
// mid-height, so FCL's 3-D distance is the planar distance. A query returns the distance from a point (a robot's
// centre) to the obstacle's surface, the nearest point on it, the unit normal l pointing from that point to the
// query point, and the surface's radius of curvature there. The last gives the normal's rate exactly,
//   ldot = (I - l l^T) pdot / (d + radius_of_curvature),
// for a disc (radius of curvature = its radius), a flat face (infinite: ldot = 0) and a corner (zero).
#pragma once

#include <Eigen/Core>
#include <memory>
#include <string>
#include <vector>

#include "caging/model/team_state.h"

namespace caging {

struct CylinderShape {
  Eigen::Vector2d center;
  double radius_m;
};

struct BoxShape {
  Eigen::Vector2d center;
  double half_x_m;
  double half_y_m;
  double yaw_rad;
};

struct ObstacleSpec {
  std::string name;
  enum class Kind { kCylinder, kBox } kind;
  CylinderShape cylinder{};
  BoxShape box{};
};

struct Proximity {
  double distance_m;               // From the query point to the surface; <= 0 means the point is inside.
  Eigen::Vector2d nearest_point;   // On the obstacle's surface.
  Eigen::Vector2d normal;          // Unit, from nearest_point to the query point.
  double radius_of_curvature_m;    // +infinity on a flat face, 0 at a corner.
};

// Every robot's proximity to every obstacle at one instant: what the environment measures (and, in the distributed
// system, publishes) and the obstacle-avoidance task reads.
class ProximityTable {
 public:
  void Resize(int robots, int obstacles);
  int robots() const { return robots_; }
  int obstacles() const { return obstacles_; }
  Proximity& at(int robot, int obstacle) { return entries_[robot * obstacles_ + obstacle]; }
  const Proximity& at(int robot, int obstacle) const { return entries_[robot * obstacles_ + obstacle]; }

 private:
  int robots_ = 0;
  int obstacles_ = 0;
  std::vector<Proximity> entries_;
};

class ObstacleField {
 public:
  ObstacleField(std::vector<ObstacleSpec> specs, double height_m);
  ~ObstacleField();
  ObstacleField(ObstacleField&&) noexcept;
  ObstacleField& operator=(ObstacleField&&) noexcept;

  int size() const { return static_cast<int>(specs_.size()); }
  const ObstacleSpec& spec(int k) const { return specs_[k]; }

  // Nearest-point query from FCL. Does not allocate. A point inside an obstacle gets distance <= 0 and the normal
  // of the nearest face (computed from the shape, since FCL reports no separating normal then).
  Proximity Query(int k, const Eigen::Vector2d& point) const;
  // Every robot against every obstacle. The table must have been sized for the team (no allocation here).
  void QueryAll(const TeamState& team, ProximityTable* table) const;

 private:
  struct Impl;
  std::vector<ObstacleSpec> specs_;
  std::unique_ptr<Impl> impl_;
};

// The normal's time derivative for a point moving at pdot, from the query's curvature.
Eigen::Vector2d NormalRate(const Proximity& proximity, const Eigen::Vector2d& pdot);

}  // namespace caging
