// The tasks of paper Section 4: each gives its error e(xi), Jacobian J = de/dxi and Jdot, in world coordinates,
// so that edot = J xidot and eddot = J xiddot + Jdot xidot.
//
// Equality tasks drive e to zero. Inequality tasks keep a distance d at or above a minimum d_M; their rows carry
// e = d - d_M (the paper's e_oa, eq. 16) and the paper's tanh activation f(d) (eq. 15). How the hierarchy uses
// them is in hierarchy.h; for the phase measure an inequality row counts only by its violation, min(e, 0).
#pragma once

#include <Eigen/Core>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "caging/model/obstacles.h"
#include "caging/model/team_state.h"

namespace caging {

// PD reference u = -kd (edot - edot_ref), edot_ref = clamp(-(kp/kd) e, +-max_error_rate): exactly u = -kd edot - kp e
// while the rate limit is not reached, and a bounded approach rate when it is.
struct Gains {
  double kp = 0;
  double kd = 0;
  double max_error_rate = 0;  // 0: unlimited.
  double Reference(double e, double edot) const;
};

struct InequalityParams {
  double min_distance_m = 0;         // d_M
  double activation_distance_m = 0;  // d_f
  double gamma_per_m = -20;          // negative
  double Activation(double d) const;  // f(d) = 1/2 + 1/2 tanh(gamma (d - d_f))
};

// Everything a task reads besides the team state. The proximities must be those of the state the task is evaluated
// at (ObstacleField::QueryAll, or what the environment published for it).
struct TaskContext {
  const ProximityTable* proximity = nullptr;  // null: no obstacles
  Eigen::Vector2d object_position = Eigen::Vector2d::Zero();
  double object_radius_m = 0;
};

// Rows written by a task, in storage preallocated for its largest size.
struct TaskRows {
  int count = 0;
  Eigen::MatrixXd J;           // count x 3n used
  Eigen::MatrixXd Jdot;        // count x 3n used
  Eigen::VectorXd e;           // error (equality) or d - d_M (inequality)
  Eigen::VectorXd activation;  // 1 for equality rows
  Eigen::VectorXi robot;       // the robot a row belongs to (-1: all of them), for per-robot logs
  Eigen::VectorXi partner;     // the second robot of a pair row, else -1

  void Reserve(int rows, int dof);
  // Starts a new row: zeroes its J and Jdot and returns its index.
  int Add(double error, double activation_value, int robot_index, int partner_index = -1);
};

class Task {
 public:
  enum class Kind { kEquality, kInequality };

  Task(std::string name, Kind kind, Gains gains) : name_(std::move(name)), kind_(kind), gains_(gains) {}
  virtual ~Task() = default;

  const std::string& name() const { return name_; }
  Kind kind() const { return kind_; }
  const Gains& gains() const { return gains_; }
  // Whether the task's error is part of the phase error e_S (eq. 32). The damping level is not.
  virtual bool in_phase_error() const { return true; }
  // Whether J is the identity with rows in coordinate order (the cascade then solves the level in least squares).
  virtual bool identity_jacobian() const { return false; }

  virtual int MaxRows(int robots, const TaskContext& context) const = 0;
  // Writes the rows. Inequality rows whose activation is below min_activation are left out (they are far from
  // their bound). Must not allocate: `out` was reserved with MaxRows.
  virtual void Evaluate(const TeamState& state, const TaskContext& context, double min_activation,
                        TaskRows* out) const = 0;

 private:
  std::string name_;
  Kind kind_;
  Gains gains_;
};

// e_ci = 1/2 (|p_i - c|^2 - rho^2), c the object's position (eqs. 7-9).
class CircleFormationTask final : public Task {
 public:
  CircleFormationTask(double radius_m, Gains gains);
  int MaxRows(int robots, const TaskContext&) const override { return robots; }
  void Evaluate(const TeamState&, const TaskContext&, double, TaskRows*) const override;

 private:
  double radius_m_;
};

// e = xi - xi_d with the heading difference wrapped (eqs. 10-11).
class IndividualRegulationTask final : public Task {
 public:
  explicit IndividualRegulationTask(Gains gains) : Task("individual_regulation", Kind::kEquality, gains) {}
  void set_targets(Eigen::VectorXd targets) { targets_ = std::move(targets); }
  const Eigen::VectorXd& targets() const { return targets_; }
  bool identity_jacobian() const override { return true; }
  int MaxRows(int robots, const TaskContext&) const override { return 3 * robots; }
  void Evaluate(const TeamState&, const TaskContext&, double, TaskRows*) const override;

 private:
  Eigen::VectorXd targets_;
};

// e_r = centroid - goal, J = (1/n)[I 0 | I 0 | ...] (eqs. 12-14, with the 1/n the paper omits).
class CooperativeRegulationTask final : public Task {
 public:
  CooperativeRegulationTask(Eigen::Vector2d goal, Gains gains)
      : Task("cooperative_regulation", Kind::kEquality, gains), goal_(goal) {}
  int MaxRows(int, const TaskContext&) const override { return 2; }
  void Evaluate(const TeamState&, const TaskContext&, double, TaskRows*) const override;

 private:
  Eigen::Vector2d goal_;
};

// Per robot and obstacle: d = distance from the robot's centre to the obstacle surface (FCL), row l^T (eqs. 16-20).
// Optionally the caged object counts as one more (disc) obstacle, with distances of its own.
class ObstacleAvoidanceTask final : public Task {
 public:
  ObstacleAvoidanceTask(InequalityParams params, Gains gains, std::optional<InequalityParams> object);
  int MaxRows(int robots, const TaskContext& context) const override;
  void Evaluate(const TeamState&, const TaskContext&, double, TaskRows*) const override;

 private:
  InequalityParams params_;
  std::optional<InequalityParams> object_;
};

// Per pair: d = |p_i - p_j|, row l^T in block i and -l^T in block j (eqs. 21-22).
class CollisionAvoidanceTask final : public Task {
 public:
  CollisionAvoidanceTask(InequalityParams params, Gains gains);
  int MaxRows(int robots, const TaskContext&) const override { return robots * (robots - 1) / 2; }
  void Evaluate(const TeamState&, const TaskContext&, double, TaskRows*) const override;

 private:
  InequalityParams params_;
};

// Robots stay inside a circle of radius R_p about the formation centroid: d = R_p - |p_i - centroid| >= d_M
// (eqs. 23-25, with the distance inside the boundary as the constrained quantity).
class PermissibleRegionTask final : public Task {
 public:
  PermissibleRegionTask(double radius_m, InequalityParams params, Gains gains);
  int MaxRows(int robots, const TaskContext&) const override { return robots; }
  void Evaluate(const TeamState&, const TaskContext&, double, TaskRows*) const override;

 private:
  double radius_m_;
  InequalityParams params_;
};

// The lowest level of every phase: u = -kd xidot on every coordinate, so that directions no task constrains
// (the heading, motion along the formation circle) come to rest instead of drifting.
class DampingTask final : public Task {
 public:
  explicit DampingTask(double kd_per_s) : Task("damping", Kind::kEquality, Gains{0.0, kd_per_s, 0.0}) {}
  bool in_phase_error() const override { return false; }
  bool identity_jacobian() const override { return true; }
  int MaxRows(int robots, const TaskContext&) const override { return 3 * robots; }
  void Evaluate(const TeamState&, const TaskContext&, double, TaskRows*) const override;
};

// A stack of tasks, one strict level per task, levels[0] with the highest priority.
using TaskStack = std::vector<std::unique_ptr<Task>>;

}  // namespace caging
