// A whole caging mission in one process: the deciding part (MissionControl), the plant (PhysicsWorld), the
// obstacles and the observing part (MissionRecorder), stepped at dt in the order the distributed system runs them:
//
//   the environment measures the state: proximities to the obstacles (FCL) and the contact forces;
//   the controller computes the wheel torques and the agent draws its decision;
//   each robot integrates its dynamics, the environment the object;
//   the environment measures the new state; the phase changes if it was decided or the waiting phase is done.
//
// Every record is checked for non-finite values before it is returned.
//
// A MeasurementChannel may stand between the true team state and the deciding part: MissionControl then sees the
// faulty measurement (in Control and Conclude); the plant, the recorder and the record's state keep the truth.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "caging/mission/measurement_faults.h"
#include "caging/mission/mission_control.h"
#include "caging/mission/mission_recorder.h"
#include "caging/mission/mission_types.h"
#include "caging/model/obstacles.h"
#include "caging/plant/physics.h"
#include "caging/scene/scene.h"

namespace caging {

class Mission {
 public:
  Mission(const Scene& scene, AgentKind agent, std::uint64_t seed);
  Mission(const Scene& scene, AgentKind agent, std::uint64_t seed, MeasurementChannel measurement);
  // Its plant refers to its own model and obstacles: neither copied nor moved.
  Mission(const Mission&) = delete;
  Mission& operator=(const Mission&) = delete;

  const Scene& scene() const { return control_.scene(); }
  bool finished() const { return control_.finished(); }
  PhaseId phase() const { return control_.phase(); }
  double time_s() const { return control_.time_s(); }
  const ObjectState& object() const { return object_; }
  const TeamState& team() const { return team_; }
  const MissionControl& control() const { return control_; }
  // Every phase change the agent decided, in order.
  const std::vector<PhaseTransition>& transitions() const { return transitions_; }

  // One control period. Throws NumericalFault before anything non-finite reaches the record.
  const StepRecord& Step();
  MissionSummary Summarize(double wall_time_s) const;

 private:
  MissionControl control_;
  MeasurementChannel measurement_;
  ObstacleField obstacles_;
  PhysicsWorld physics_;
  MissionRecorder recorder_;
  TeamState team_;
  ObjectState object_;
  ProximityTable proximity_;       // of the current state
  Eigen::VectorXd contact_force_;  // on each robot at the current state
  Eigen::Vector2d push_on_object_ = Eigen::Vector2d::Zero();
  StepRecord record_;
  std::vector<PhaseTransition> transitions_;
};

}  // namespace caging
