// The deciding part of a mission: phases, decision agent, controller, parking assignment and the mission clock.
// It holds no plant: given the state at the start of a control period (the team, the object, the proximities to
// the obstacles and the contact forces, as the environment measures them) it gives every robot's wheel torques,
// and once the plant has moved it decides the next phase. The one-process Mission and the distributed coordinator
// both drive it, so both run the same decisions on the same numbers.
//
// The agent decides the transitions formation -> grip -> manipulation -> waiting, drawing its decision from the
// period's alpha in Control(); the decision takes effect in Conclude(). The recovering DTMC may also go back one
// phase, from grip or manipulation (docs/mathematics.md, 8.1); for it Control() also evaluates the previous
// phase's error on the same state. Waiting is the last phase (the chain's
// absorbing state); the mission is done when its task is accomplished: every robot within parking_tolerance_m and
// parking_heading_tolerance_rad of its slot and slower than rest_speed_m_s. Otherwise it ends at max_sim_time_s.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <vector>

#include "caging/decision/agents.h"
#include "caging/control/controller.h"
#include "caging/mission/mission_types.h"
#include "caging/model/obstacles.h"
#include "caging/decision/phases.h"
#include "caging/model/robot_model.h"
#include "caging/scene/scene.h"

namespace caging {

class MissionControl {
 public:
  MissionControl(const Scene& scene, AgentKind agent, std::uint64_t seed);
  // Its task context points at its own table: neither copied nor moved.
  MissionControl(const MissionControl&) = delete;
  MissionControl& operator=(const MissionControl&) = delete;

  const Scene& scene() const { return scene_; }
  const RobotinoModel& model() const { return model_; }
  AgentKind agent() const { return agent_kind_; }
  std::uint64_t seed() const { return seed_; }
  PhaseId phase() const { return phase_; }
  long steps() const { return steps_; }
  double time_s() const { return steps_ * scene_.dt_s; }
  bool finished() const;
  // The latest entry into each phase (a phase re-entered after going back keeps its latest entry time).
  const std::array<std::optional<double>, kPhaseCount + 1>& entry_times() const { return entry_times_; }
  // The phase the decision drawn in the current period's Control() leads to (phase() if it stays); Conclude()
  // enters it.
  PhaseId decided_phase() const { return decided_; }
  // How many times the agent went back to an earlier phase.
  int back_transitions() const { return back_transitions_; }
  // Parking slot of each robot (identity until the waiting phase is entered).
  const std::vector<int>& parking_slots() const { return parking_slot_; }
  MissionOutcome Outcome() const;
  // The same into `into`, whose parking slots keep their storage (a realtime period allocates nothing).
  void CopyOutcomeTo(MissionOutcome* into) const;

  // The period's control from the state at its start. Fills the record's control part (step, time, phase, alpha,
  // phase error, requested wrench, commanded wheel torques, task errors) and draws the agent's decision.
  const ControlOutput& Control(const TeamState& team, const ObjectState& object, const ProximityTable& proximity,
                               const Eigen::VectorXd& contact_force, StepRecord* record);
  // Closes the period with the state the plant reached: the clock advances, the decision drawn in Control takes
  // effect, and the waiting phase ends when the robots are parked and at rest.
  void Conclude(const TeamState& team, const ObjectState& object);

  // A period run without control (the distributed system, while a participant is missing: the robots hold a
  // safe stop): in place of Control(), it fills the record's control part with the phase and the last alpha, zero
  // wrenches and torques and `held` set, and draws no decision. Conclude() closes it as any other period.
  void Hold(StepRecord* record);
  // Takes over a mission another coordinator ran up to outcome.steps: its clock, phase, entry times and parking
  // slots (a hot standby taking over). The agent keeps its own generator.
  void Resume(const MissionOutcome& outcome);
  // As Resume, within period outcome.steps: another coordinator ran its control there, in outcome.phase, and its
  // agent decided `decided`. The next Conclude() closes that period as the other would have: it enters the decided
  // phase (assigning the parking slots from the state it is given, on entering waiting) or ends the waiting phase.
  void ResumeWithinPeriod(const MissionOutcome& outcome, PhaseId decided);
  // |e_S|_2 of `phase`'s tasks (eq. 32) on a state, with that state's proximities, as Control() measures the
  // active phase. Does not change the mission; does not allocate.
  double PhaseErrorNorm(PhaseId phase, const TeamState& team, const ObjectState& object,
                        const ProximityTable& proximity);

 private:
  void EnterPhase(PhaseId next, const TeamState& team, const ObjectState& object);
  bool ParkedAndAtRest(const TeamState& team) const;
  void FillTaskErrors(const PhaseStack& stack, const TeamState& team, TaskErrorLog* log);

  Scene scene_;
  AgentKind agent_kind_;
  std::uint64_t seed_;
  RobotinoModel model_;
  std::vector<PhaseStack> phases_;
  std::unique_ptr<DecisionAgent> agent_;
  ProximityTable sizes_;  // an empty table of the scene's dimensions, to size the controller
  TaskContext context_;
  TaskStackController controller_;
  ControlOutput control_;
  double alpha_ = 0;  // eq. (35) of control_'s phase error
  TaskRows log_rows_;
  std::vector<int> parking_slot_;

  PhaseId phase_ = PhaseId::kFormation;
  long steps_ = 0;
  PhaseId decided_ = PhaseId::kFormation;  // the decision drawn in the current period
  int back_transitions_ = 0;
  std::array<std::optional<double>, kPhaseCount + 1> entry_times_;
};

}  // namespace caging
