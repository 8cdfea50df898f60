#include "caging/model/obstacles.h"

#include <cmath>
#include <fcl/geometry/shape/box.h>
#include <fcl/geometry/shape/cylinder.h>
#include <fcl/geometry/shape/sphere.h>
#include <fcl/narrowphase/distance.h>
#include <limits>
#include <stdexcept>

namespace caging {

namespace {

constexpr double kInfinity = std::numeric_limits<double>::infinity();

// Distance queries are made with a sphere this small: the answer is the point-to-surface distance up to it.
constexpr double kQueryRadius = 1e-9;

Eigen::Matrix2d Rotation2(double yaw) {
  Eigen::Matrix2d R;
  R << std::cos(yaw), -std::sin(yaw), std::sin(yaw), std::cos(yaw);
  return R;
}

// Inside a shape FCL's separating-distance query has nothing to report; these give the signed answer there.
Proximity InsideCylinder(const CylinderShape& c, const Eigen::Vector2d& p) {
  const Eigen::Vector2d offset = p - c.center;
  const double r = offset.norm();
  const Eigen::Vector2d l = r > 0 ? Eigen::Vector2d(offset / r) : Eigen::Vector2d::UnitX();
  return {r - c.radius_m, c.center + c.radius_m * l, l, c.radius_m};
}

Proximity InsideBox(const BoxShape& b, const Eigen::Vector2d& p) {
  const Eigen::Matrix2d R = Rotation2(b.yaw_rad);
  const Eigen::Vector2d local = R.transpose() * (p - b.center);
  const double gap_x = b.half_x_m - std::abs(local.x());
  const double gap_y = b.half_y_m - std::abs(local.y());
  Eigen::Vector2d n_local, surface_local = local;
  if (gap_x < gap_y) {
    n_local = Eigen::Vector2d(local.x() >= 0 ? 1.0 : -1.0, 0.0);
    surface_local.x() = n_local.x() * b.half_x_m;
  } else {
    n_local = Eigen::Vector2d(0.0, local.y() >= 0 ? 1.0 : -1.0);
    surface_local.y() = n_local.y() * b.half_y_m;
  }
  // The normal points from the surface to the query point: inward here, so flip it to keep "away from the obstacle".
  return {-std::min(gap_x, gap_y), b.center + R * surface_local, R * n_local, kInfinity};
}

}  // namespace

struct ObstacleField::Impl {
  std::vector<std::shared_ptr<fcl::CollisionGeometryd>> geometry;
  std::vector<fcl::Transform3d> pose;
  fcl::Sphered query_sphere{kQueryRadius};
  fcl::DistanceRequestd request;
};

ObstacleField::ObstacleField(std::vector<ObstacleSpec> specs, double height_m)
    : specs_(std::move(specs)), impl_(std::make_unique<Impl>()) {
  if (!(height_m > 0)) throw std::invalid_argument("ObstacleField: height must be positive");
  impl_->request.enable_nearest_points = true;
  impl_->request.gjk_solver_type = fcl::GST_LIBCCD;
  for (const ObstacleSpec& s : specs_) {
    fcl::Transform3d pose = fcl::Transform3d::Identity();
    if (s.kind == ObstacleSpec::Kind::kCylinder) {
      if (!(s.cylinder.radius_m > 0)) throw std::invalid_argument("obstacle '" + s.name + "': radius must be positive");
      impl_->geometry.push_back(std::make_shared<fcl::Cylinderd>(s.cylinder.radius_m, height_m));
      pose.translation() << s.cylinder.center.x(), s.cylinder.center.y(), 0.0;
    } else {
      if (!(s.box.half_x_m > 0) || !(s.box.half_y_m > 0)) {
        throw std::invalid_argument("obstacle '" + s.name + "': box half lengths must be positive");
      }
      impl_->geometry.push_back(std::make_shared<fcl::Boxd>(2 * s.box.half_x_m, 2 * s.box.half_y_m, height_m));
      pose.linear() = Eigen::AngleAxisd(s.box.yaw_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix();
      pose.translation() << s.box.center.x(), s.box.center.y(), 0.0;
    }
    impl_->pose.push_back(pose);
  }
}

ObstacleField::~ObstacleField() = default;
ObstacleField::ObstacleField(ObstacleField&&) noexcept = default;
ObstacleField& ObstacleField::operator=(ObstacleField&&) noexcept = default;

Proximity ObstacleField::Query(int k, const Eigen::Vector2d& point) const {
  const ObstacleSpec& s = specs_[k];
  fcl::Transform3d query_pose = fcl::Transform3d::Identity();
  query_pose.translation() << point.x(), point.y(), 0.0;
  fcl::DistanceResultd result;
  fcl::distance(impl_->geometry[k].get(), impl_->pose[k], &impl_->query_sphere, query_pose, impl_->request, result);
  const double distance = result.min_distance + kQueryRadius;
  if (!(result.min_distance > 0)) {
    return s.kind == ObstacleSpec::Kind::kCylinder ? InsideCylinder(s.cylinder, point) : InsideBox(s.box, point);
  }
  const Eigen::Vector2d nearest = result.nearest_points[0].head<2>();
  // The normal is taken from the exact nearest point: (p - x_o)/d, not from the sphere's point (offset by its radius).
  const Eigen::Vector2d normal = (point - nearest) / (point - nearest).norm();
  double curvature_radius = kInfinity;
  if (s.kind == ObstacleSpec::Kind::kCylinder) {
    curvature_radius = s.cylinder.radius_m;
  } else {
    const Eigen::Vector2d local = Rotation2(s.box.yaw_rad).transpose() * (nearest - s.box.center);
    const double tol = 1e-9 * (1.0 + s.box.half_x_m + s.box.half_y_m);
    const bool at_corner = std::abs(std::abs(local.x()) - s.box.half_x_m) < tol &&
                           std::abs(std::abs(local.y()) - s.box.half_y_m) < tol;
    if (at_corner) curvature_radius = 0.0;
  }
  return {distance, nearest, normal, curvature_radius};
}

void ProximityTable::Resize(int robots, int obstacles) {
  robots_ = robots;
  obstacles_ = obstacles;
  entries_.assign(static_cast<size_t>(robots) * obstacles, Proximity{});
}

void ObstacleField::QueryAll(const TeamState& team, ProximityTable* table) const {
  if (table->robots() != team.robots() || table->obstacles() != size()) {
    throw std::invalid_argument("ObstacleField::QueryAll: table is " + std::to_string(table->robots()) + " x " +
                                std::to_string(table->obstacles()) + ", needs " + std::to_string(team.robots()) +
                                " x " + std::to_string(size()));
  }
  for (int i = 0; i < team.robots(); ++i) {
    for (int k = 0; k < size(); ++k) table->at(i, k) = Query(k, team.position(i));
  }
}

Eigen::Vector2d NormalRate(const Proximity& proximity, const Eigen::Vector2d& pdot) {
  if (std::isinf(proximity.radius_of_curvature_m)) return Eigen::Vector2d::Zero();
  const Eigen::Vector2d& l = proximity.normal;
  const Eigen::Vector2d tangential = pdot - l * l.dot(pdot);
  return tangential / (proximity.distance_m + proximity.radius_of_curvature_m);
}

}  // namespace caging
