#include "caging/control/tasks.h"

#include <algorithm>
#include <cmath>

#include "caging/model/robot_model.h"

namespace caging {

double Gains::Reference(double e, double edot) const {
  if (kd <= 0) return -kp * e;
  double rate_ref = -(kp / kd) * e;
  if (max_error_rate > 0) rate_ref = std::clamp(rate_ref, -max_error_rate, max_error_rate);
  return -kd * (edot - rate_ref);
}

double InequalityParams::Activation(double d) const {
  return 0.5 + 0.5 * std::tanh(gamma_per_m * (d - activation_distance_m));
}

void TaskRows::Reserve(int rows, int dof) {
  count = 0;
  J.setZero(rows, dof);
  Jdot.setZero(rows, dof);
  e.setZero(rows);
  activation.setZero(rows);
  robot.setZero(rows);
  partner.setZero(rows);
}

int TaskRows::Add(double error, double activation_value, int robot_index, int partner_index) {
  const int row = count++;
  J.row(row).setZero();
  Jdot.row(row).setZero();
  e(row) = error;
  activation(row) = activation_value;
  robot(row) = robot_index;
  partner(row) = partner_index;
  return row;
}

CircleFormationTask::CircleFormationTask(double radius_m, Gains gains)
    : Task("circle_formation", Kind::kEquality, gains), radius_m_(radius_m) {}

void CircleFormationTask::Evaluate(const TeamState& s, const TaskContext& ctx, double, TaskRows* out) const {
  out->count = 0;
  for (int i = 0; i < s.robots(); ++i) {
    const Eigen::Vector2d offset = s.position(i) - ctx.object_position;
    const int row = out->Add(0.5 * (offset.squaredNorm() - radius_m_ * radius_m_), 1.0, i);
    out->J.block<1, 2>(row, 3 * i) = offset.transpose();
    out->Jdot.block<1, 2>(row, 3 * i) = s.velocity(i).transpose();
  }
}

void IndividualRegulationTask::Evaluate(const TeamState& s, const TaskContext&, double, TaskRows* out) const {
  out->count = 0;
  for (int k = 0; k < 3 * s.robots(); ++k) {
    double error = s.q(k) - targets_(k);
    if (k % 3 == 2) error = WrapAngle(error);
    const int row = out->Add(error, 1.0, k / 3);
    out->J(row, k) = 1.0;
  }
}

void CooperativeRegulationTask::Evaluate(const TeamState& s, const TaskContext&, double, TaskRows* out) const {
  out->count = 0;
  const int n = s.robots();
  Eigen::Vector2d centroid = Eigen::Vector2d::Zero();
  for (int i = 0; i < n; ++i) centroid += s.position(i);
  centroid /= n;
  for (int axis = 0; axis < 2; ++axis) {
    const int row = out->Add(centroid(axis) - goal_(axis), 1.0, -1);
    for (int i = 0; i < n; ++i) out->J(row, 3 * i + axis) = 1.0 / n;
  }
}

ObstacleAvoidanceTask::ObstacleAvoidanceTask(InequalityParams params, Gains gains,
                                             std::optional<InequalityParams> object)
    : Task("obstacle_avoidance", Kind::kInequality, gains), params_(params), object_(object) {}

int ObstacleAvoidanceTask::MaxRows(int robots, const TaskContext& ctx) const {
  const int obstacles = ctx.proximity ? ctx.proximity->obstacles() : 0;
  return robots * (obstacles + (object_ ? 1 : 0));
}

void ObstacleAvoidanceTask::Evaluate(const TeamState& s, const TaskContext& ctx, double min_activation,
                                     TaskRows* out) const {
  out->count = 0;
  const int obstacles = ctx.proximity ? ctx.proximity->obstacles() : 0;
  for (int i = 0; i < s.robots(); ++i) {
    const Eigen::Vector2d p = s.position(i);
    const Eigen::Vector2d pdot = s.velocity(i);
    for (int k = 0; k < obstacles + (object_ ? 1 : 0); ++k) {
      Proximity prox;
      const InequalityParams& params = k < obstacles ? params_ : *object_;
      if (k < obstacles) {
        prox = ctx.proximity->at(i, k);
      } else {  // The object: a disc, exactly as a cylinder obstacle.
        const Eigen::Vector2d offset = p - ctx.object_position;
        const double r = offset.norm();
        const Eigen::Vector2d l = r > 0 ? Eigen::Vector2d(offset / r) : Eigen::Vector2d::UnitX();
        prox = {r - ctx.object_radius_m, ctx.object_position + ctx.object_radius_m * l, l, ctx.object_radius_m};
      }
      const double f = params.Activation(prox.distance_m);
      if (f < min_activation) continue;
      const int row = out->Add(prox.distance_m - params.min_distance_m, f, i);
      out->J.block<1, 2>(row, 3 * i) = prox.normal.transpose();
      out->Jdot.block<1, 2>(row, 3 * i) = NormalRate(prox, pdot).transpose();
    }
  }
}

CollisionAvoidanceTask::CollisionAvoidanceTask(InequalityParams params, Gains gains)
    : Task("collision_avoidance", Kind::kInequality, gains), params_(params) {}

void CollisionAvoidanceTask::Evaluate(const TeamState& s, const TaskContext&, double min_activation,
                                      TaskRows* out) const {
  out->count = 0;
  for (int i = 0; i < s.robots(); ++i) {
    for (int j = i + 1; j < s.robots(); ++j) {
      const Eigen::Vector2d offset = s.position(i) - s.position(j);
      const double d = offset.norm();
      const double f = params_.Activation(d);
      if (f < min_activation || !(d > 0)) continue;
      const Eigen::Vector2d l = offset / d;
      const Eigen::Vector2d rel_velocity = s.velocity(i) - s.velocity(j);
      const Eigen::Vector2d ldot = (rel_velocity - l * l.dot(rel_velocity)) / d;
      const int row = out->Add(d - params_.min_distance_m, f, i, j);
      out->J.block<1, 2>(row, 3 * i) = l.transpose();
      out->J.block<1, 2>(row, 3 * j) = -l.transpose();
      out->Jdot.block<1, 2>(row, 3 * i) = ldot.transpose();
      out->Jdot.block<1, 2>(row, 3 * j) = -ldot.transpose();
    }
  }
}

PermissibleRegionTask::PermissibleRegionTask(double radius_m, InequalityParams params, Gains gains)
    : Task("permissible_region", Kind::kInequality, gains), radius_m_(radius_m), params_(params) {}

void PermissibleRegionTask::Evaluate(const TeamState& s, const TaskContext&, double min_activation,
                                     TaskRows* out) const {
  out->count = 0;
  const int n = s.robots();
  Eigen::Vector2d centroid = Eigen::Vector2d::Zero(), centroid_rate = Eigen::Vector2d::Zero();
  for (int i = 0; i < n; ++i) {
    centroid += s.position(i);
    centroid_rate += s.velocity(i);
  }
  centroid /= n;
  centroid_rate /= n;
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector2d w = s.position(i) - centroid;
    const double r = w.norm();
    const double d = radius_m_ - r;
    const double f = params_.Activation(d);
    if (f < min_activation || !(r > 0)) continue;
    const Eigen::Vector2d u = w / r;
    const Eigen::Vector2d wdot = s.velocity(i) - centroid_rate;
    const Eigen::Vector2d udot = (wdot - u * u.dot(wdot)) / r;
    const int row = out->Add(d - params_.min_distance_m, f, i);
    // d depends on every robot through the centroid: dd/dp_k = -u^T (delta_ik - 1/n).
    for (int k = 0; k < n; ++k) {
      const double weight = (k == i ? 1.0 : 0.0) - 1.0 / n;
      out->J.block<1, 2>(row, 3 * k) = -weight * u.transpose();
      out->Jdot.block<1, 2>(row, 3 * k) = -weight * udot.transpose();
    }
  }
}

void DampingTask::Evaluate(const TeamState& s, const TaskContext&, double, TaskRows* out) const {
  out->count = 0;
  for (int k = 0; k < 3 * s.robots(); ++k) {
    const int row = out->Add(0.0, 1.0, k / 3);
    out->J(row, k) = 1.0;
  }
}

}  // namespace caging
