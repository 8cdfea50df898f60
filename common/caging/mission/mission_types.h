// What a mission produces, whoever runs it (one process, or the distributed system): the record of each control
// period, the summary, and the numerical fault that stops a run.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "caging/decision/agents.h"
#include "caging/decision/phases.h"
#include "caging/plant/physics.h"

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

  // Every vector at its size for a team of `robots`, so that no period's log allocates.
  void Resize(int robots) {
    obstacle_margin.setZero(robots);
    collision_margin.setZero(robots);
    permissible_margin.setZero(robots);
    circle.setZero(robots);
    regulation.setZero(3 * robots);
  }
  // No task's errors, keeping the vectors' storage. What a flag does not mark is not the period's.
  void Clear() {
    has_obstacle = has_collision = has_permissible = has_circle = has_cooperative = has_regulation = false;
    cooperative.setZero();
  }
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
  // The period ran without control because a participant was missing: the robots held a safe stop.
  bool held = false;
  // Records in a row before this one with the same measurement of the object (the environment's replica, term and
  // tick): 0 where it is newer than the record before's; 1, 2, ... while the environment is down, stalled or late,
  // where the record repeats the object as last measured. Down or stalled, the object's physics, which runs there,
  // stood still with it; late, it went on and only the record repeats it. Either way the robots worked out their
  // contact against that object, and an overlap with it is not one with the object as it moved.
  long object_age = 0;
};

// What a participant of a distributed run went through: a fault a user injected (caging-launch --fault KIND:...),
// or a death nobody injected (crash).
enum class ParticipantFault { kKill, kFreeze, kDelay, kDrop, kStale, kSpin, kCrash, kSpurious };
// As faults are spelt (fault_spec.h) and summary.json names them: "kill", "freeze", "delay", "drop", "stale",
// "spin", "crash", "spurious".
const char* ParticipantFaultName(ParticipantFault kind);
// The kind so spelt, if any.
std::optional<ParticipantFault> ParticipantFaultNamed(const std::string& name);

// A robot's name wherever robots are named (participants, faults, reports): "robot-K".
std::string RobotName(int robot);
// K of "robot-K" (decimal, no sign, no leading zeros), if the name is one.
std::optional<int> RobotNamed(const std::string& name);

// A fault a run went through: what was done to whom, and when the system noticed and got over it (mission time,
// s). Detection and recovery are empty when they did not happen.
struct FaultReport {
  ParticipantFault kind = ParticipantFault::kCrash;
  std::string participant;  // "robot-1", "environment", "coordinator"
  std::string detail;       // the parameters, as given
  double injected_s = 0;
  std::optional<double> detected_s, recovered_s;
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
  long recorded_steps = 0;           // the periods the verdict covers: all of them but where a recording ended early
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
  long held_steps = 0;               // periods without control (a participant missing)
  std::vector<FaultReport> faults;   // distributed runs: every fault, in the order injected
};

// How the deciding part left the mission: what the verdict needs besides the states.
struct MissionOutcome {
  AgentKind agent = AgentKind::kDtmc;
  std::uint64_t seed = 0;
  long steps = 0;
  double time_s = 0;
  PhaseId phase = PhaseId::kFormation;
  std::array<std::optional<double>, kPhaseCount + 1> entry_times_s;
  std::vector<int> parking_slots;
};

// A phase change the agent decided, with the left phase's error as the agent measured it and as it truly was
// (the two differ only under a measurement fault). A transition to a later phase whose true error is above the
// FSM's flag is premature (docs/experiment.md).
struct PhaseTransition {
  long step = 0;        // the period whose decision it was
  double time_s = 0;    // at that period's start
  PhaseId from = PhaseId::kFormation, to = PhaseId::kFormation;
  double measured_error_norm = 0;
  double true_error_norm = 0;
};

// Throws NumericalFault naming the first non-finite quantity of the record.
void CheckRecordFinite(const StepRecord& record);

}  // namespace caging
