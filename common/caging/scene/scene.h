// A scene with every parameter resolved: what config/*.textproto describes (schema: idl/caging/config.proto),
// after parsing and validation by io/config.h. It gathers the parameters each concern defines (the robot's, the
// tasks', the hierarchy's, the plant's) with the phases' and the agents'. The core takes this plain struct and knows
// nothing of files.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "caging/control/hierarchy.h"
#include "caging/control/tasks.h"
#include "caging/model/obstacles.h"
#include "caging/model/robot_model.h"
#include "caging/plant/physics.h"

namespace caging {

struct InequalitySpec {
  InequalityParams params;
  Gains gains;
};

struct FormationPhaseParams {
  InequalitySpec obstacle;
  InequalityParams object;  // the caged object as an obstacle (gamma and gains from `obstacle`)
  InequalitySpec collision;
  Gains circle;
};

struct ManipulationPhaseParams {
  InequalitySpec obstacle;
  InequalitySpec collision;
  double permissible_radius_m = 2.5;
  InequalitySpec permissible;
  Gains cooperative;
};

struct WaitingPhaseParams {
  InequalitySpec obstacle;
  InequalityParams object;
  InequalitySpec collision;
  Gains regulation;
};

struct AgentParams {
  double p_stay = 1499.0 / 1500.0;
  double fsm_alpha_threshold = 0.001;
  std::uint64_t default_seed = 1;
};

struct Scene {
  std::string name;
  // FNV-1a of the parsed config, serialized deterministically: equal for two files that say the same thing.
  std::uint64_t digest = 0;
  double dt_s = 0.01;
  double max_sim_time_s = 120;
  double formation_radius_m = 2.5;
  double parking_tolerance_m = 0.05;
  double parking_heading_tolerance_rad = 0.05;
  double rest_speed_m_s = 0.01;
  double obstacle_clearance_tolerance_m = 0.02;

  RobotParams robot;
  std::vector<Eigen::Vector3d> robot_start;  // [x, y, theta]
  std::vector<Eigen::Vector3d> parking;

  ObjectParams object;
  Eigen::Vector2d object_start = Eigen::Vector2d::Zero();
  Eigen::Vector2d object_goal = Eigen::Vector2d::Zero();
  double goal_tolerance_m = 0.25;

  std::vector<ObstacleSpec> obstacles;
  double obstacle_height_m = 1.0;
  ContactParams contact;

  FormationPhaseParams formation;
  FormationPhaseParams grip;
  ManipulationPhaseParams manipulation;
  WaitingPhaseParams waiting;
  double null_space_damping_per_s = 2.0;
  bool compensate_contact_forces = true;

  HierarchyParams hierarchy;
  AgentParams agent;

  int robots() const { return static_cast<int>(robot_start.size()); }
  // 2 rho sin(pi / n): neighbours' distance on the formation circle.
  double chord_m() const;
  // The control periods in one simulated second, rounded, at least 1 (for a progress line once a second; a step
  // too small to count in a long stays a huge number, not an overflow).
  long periods_per_second() const;
};

}  // namespace caging
