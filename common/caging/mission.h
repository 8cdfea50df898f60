// A whole caging mission in one process: phases, decision agent, controller and plant, stepped at dt.
//
// Per control period: the controller computes wheel torques for the active phase from the current state; the agent
// decides from that phase's alpha whether the next period runs the next phase; the plant advances by dt; the step's
// record is checked for non-finite values and the safety and caging figures are updated. The agent decides the
// transitions formation -> grip -> manipulation -> waiting; waiting is the last phase (the chain's absorbing
// state), and the mission is done when its task is accomplished: every robot within parking_tolerance_m and
// parking_heading_tolerance_rad of its slot and slower than rest_speed_m_s. Otherwise it ends at max_sim_time_s.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "caging/agents.h"
#include "caging/caging.h"
#include "caging/controller.h"
#include "caging/obstacles.h"
#include "caging/phases.h"
#include "caging/physics.h"
#include "caging/robot_model.h"
#include "caging/scene.h"

namespace caging {

// A NaN or infinity inside a run: which step and which quantity.
class NumericalFault : public std::runtime_error {
 public:
  NumericalFault(long step, double time_s, const std::string& quantity);
  long step() const { return step_; }
  const std::string& quantity() const { return quantity_; }

 private:
  long step_;
  std::string quantity_;
};

// The active phase's task errors as logged: per robot for the inequality tasks (its smallest d - d_M over
// obstacles, over other robots, to the permissible boundary), the equality tasks' errors as they are.
struct TaskErrorLog {
  bool has_obstacle = false, has_collision = false, has_permissible = false;
  bool has_circle = false, has_cooperative = false, has_regulation = false;
  Eigen::VectorXd obstacle_margin, collision_margin, permissible_margin;  // n each
  Eigen::VectorXd circle;        // n
  Eigen::Vector2d cooperative = Eigen::Vector2d::Zero();
  Eigen::VectorXd regulation;    // 3n
};

struct StepRecord {
  long step = 0;
  double time_s = 0;                 // at the start of the period
  PhaseId phase = PhaseId::kFormation;
  double alpha = 0;
  double phase_error_norm = 0;
  Eigen::VectorXd pose;              // 3n at the start of the period
  Eigen::VectorXd body_twist;        // 3n, eta_B
  Eigen::VectorXd wrench_requested;  // 3n, tau_B from the cascade
  Eigen::VectorXd wheel_torques;     // 3n, as applied (after scaling and clipping)
  ObjectState object;
  TaskErrorLog errors;
};

struct MissionSummary {
  std::string scene;
  bool success = false;
  std::vector<std::string> failures;
  AgentKind agent = AgentKind::kDtmc;
  std::uint64_t seed = 0;
  int robots = 0;
  double sim_time_s = 0;
  long steps = 0;
  double wall_time_s = 0;
  std::array<std::optional<double>, kPhaseCount + 1> phase_entry_times_s;  // formation .. waiting, then done
  double final_object_error_m = 0;
  double final_parking_error_m = 0;
  double min_robot_obstacle_clearance_m = 0;
  double min_robot_robot_clearance_m = 0;
  double min_robot_object_clearance_m = 0;
  double min_obstacle_margin_m = 0;  // clearance less the active phase's d_M - r: >= -tolerance when safe
  double caged_fraction_in_manipulation = 0;
  long manipulation_steps = 0;
};

class Mission {
 public:
  Mission(const Scene& scene, AgentKind agent, std::uint64_t seed);

  const Scene& scene() const { return scene_; }
  bool finished() const { return phase_ == PhaseId::kDone || time_s_ >= scene_.max_sim_time_s - 0.5 * scene_.dt_s; }
  PhaseId phase() const { return phase_; }
  double time_s() const { return time_s_; }
  const ObjectState& object() const { return object_; }
  const TeamState& team() const { return team_; }

  // One control period. Throws NumericalFault before anything non-finite reaches the record.
  const StepRecord& Step();
  MissionSummary Summarize(double wall_time_s) const;

 private:
  void EnterPhase(PhaseId next);
  bool ParkedAndAtRest() const;
  void FillTaskErrors(const PhaseStack& phase);
  void UpdateSafety();
  void CheckFinite() const;

  Scene scene_;
  AgentKind agent_kind_;
  std::uint64_t seed_;
  RobotinoModel model_;
  ObstacleField obstacles_;
  ProximityTable proximity_;  // of the current state
  std::vector<PhaseStack> phases_;
  std::unique_ptr<DecisionAgent> agent_;
  TaskContext context_;
  TaskStackController controller_;
  PhysicsWorld physics_;
  CagingOracle oracle_;

  TeamState team_;
  ObjectState object_;
  Eigen::VectorXd contact_force_;
  ControlOutput control_;
  StepRecord record_;
  TaskRows log_rows_;
  std::vector<int> parking_slot_;

  PhaseId phase_ = PhaseId::kFormation;
  double time_s_ = 0;
  long steps_ = 0;
  std::array<std::optional<double>, kPhaseCount + 1> entry_times_;
  double min_obstacle_clearance_, min_robot_clearance_, min_object_clearance_, min_obstacle_margin_;
  long manipulation_steps_ = 0, caged_steps_ = 0;
};

}  // namespace caging
