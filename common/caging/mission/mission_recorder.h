// The observing part of a mission: the state part of each period's record, the safety figures (clearances to
// obstacles, robots and the object, the margin to the active phase's d_M), the caging condition at every
// manipulation period, and the summary with its verdict. It only reads states: the one-process Mission feeds it
// from memory, the distributed recorder from what crossed the wire.
#pragma once

#include <Eigen/Core>

#include "caging/model/caging.h"
#include "caging/mission/mission_types.h"
#include "caging/model/obstacles.h"
#include "caging/scene/scene.h"
#include "caging/model/team_state.h"

namespace caging {

// The state part of a record: poses, body twists and the object at the period's start.
void FillStateRecord(const TeamState& team, const ObjectState& object, StepRecord* record);

class MissionRecorder {
 public:
  explicit MissionRecorder(const Scene& scene);

  // A state the team was in, with the phase that was active (it sets d_M) and that state's proximities.
  void ObserveState(const TeamState& team, const ObjectState& object, const ProximityTable& proximity, PhaseId phase);
  // The start of a control period run in `phase`: caging is checked at every manipulation period.
  void ObservePeriod(const TeamState& team, const ObjectState& object, PhaseId phase);

  // The verdict after the last period, with the final state.
  MissionSummary Summarize(const MissionOutcome& outcome, const TeamState& team, const ObjectState& object,
                           double wall_time_s) const;
  // The verdict of a recording that ended after `recorded_steps` periods, before the run did (a sample it needed
  // never came, a process died, the run was interrupted): the figures of the recorded periods and the failures
  // they show, never a success. What only the final state or the missing periods could show (the object at its
  // goal, the robots parked, caged throughout) is not judged, and the first failure says so; the final errors
  // are not known (NaN, written as null).
  MissionSummary SummarizeRecordedPart(const MissionOutcome& outcome, int robots, long recorded_steps,
                                       double wall_time_s) const;

 private:
  MissionSummary Figures(const MissionOutcome& outcome, int robots, double wall_time_s) const;
  void AddPhaseOrderFailure(const MissionOutcome& outcome, MissionSummary* s) const;
  void AddClearanceFailures(MissionSummary* s) const;

  Scene scene_;
  CagingOracle oracle_;
  double min_obstacle_clearance_, min_robot_clearance_, min_object_clearance_, min_obstacle_margin_;
  long manipulation_steps_ = 0, caged_steps_ = 0;
};

}  // namespace caging
