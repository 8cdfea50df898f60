#include "caging/mission/mission.h"

#include <utility>

namespace caging {

Mission::Mission(const Scene& scene, AgentKind agent, std::uint64_t seed)
    : Mission(scene, agent, seed, MeasurementChannel()) {}

Mission::Mission(const Scene& scene, AgentKind agent, std::uint64_t seed, MeasurementChannel measurement)
    : control_(scene, agent, seed),
      measurement_(std::move(measurement)),
      obstacles_(scene.obstacles, scene.obstacle_height_m),
      physics_(control_.model(), obstacles_, scene.object, scene.contact),
      recorder_(scene),
      team_(scene.robots()),
      contact_force_(Eigen::VectorXd::Zero(3 * scene.robots())) {
  for (int i = 0; i < scene.robots(); ++i) team_.q.segment<3>(3 * i) = scene.robot_start[i];
  object_.position = scene.object_start;
  proximity_.Resize(scene.robots(), obstacles_.size());
  obstacles_.QueryAll(team_, &proximity_);
  recorder_.ObserveState(team_, object_, proximity_, control_.phase());
  transitions_.reserve(16);  // a step allocates only past this many transitions
}

const StepRecord& Mission::Step() {
  const PhaseId phase = control_.phase();
  physics_.ComputeContacts(team_, object_, &contact_force_, &push_on_object_);
  const Scene& scene = control_.scene();
  const TeamState& seen = measurement_.Observe(control_.steps(), control_.time_s(), team_);
  const ControlOutput& out = control_.Control(seen, object_, proximity_, contact_force_, &record_);
  if (control_.decided_phase() != phase) {
    const double truth = &seen == &team_ ? record_.phase_error_norm
                             : control_.PhaseErrorNorm(phase, team_, object_, proximity_);
    transitions_.push_back(
        PhaseTransition{record_.step, record_.time_s, phase, control_.decided_phase(), record_.phase_error_norm, truth});
  }
  FillStateRecord(team_, object_, &record_);
  const RobotinoModel& model = control_.model();
  for (int i = 0; i < team_.robots(); ++i) {  // what the robots apply: clipped per wheel
    record_.wheel_torques.segment<3>(3 * i) = model.ClipWheelTorques(out.wheel_torques.segment<3>(3 * i));
  }
  CheckRecordFinite(record_);
  if (!contact_force_.allFinite()) throw NumericalFault(record_.step, record_.time_s, "contact forces");
  recorder_.ObservePeriod(team_, object_, phase);

  for (int i = 0; i < team_.robots(); ++i) {
    AdvanceRobot(model, scene.dt_s, physics_.substeps(), out.wheel_torques.segment<3>(3 * i),
                 contact_force_.segment<2>(3 * i), team_.q.segment<3>(3 * i), team_.qdot.segment<3>(3 * i));
  }
  physics_.AdvanceObject(scene.dt_s, push_on_object_, &object_);
  if (!team_.q.allFinite() || !team_.qdot.allFinite() || !object_.position.allFinite()) {
    throw NumericalFault(record_.step + 1, record_.time_s + scene.dt_s, "plant state after integration");
  }
  obstacles_.QueryAll(team_, &proximity_);
  recorder_.ObserveState(team_, object_, proximity_, phase);
  // The state the plant reached is the measurement of the next period (time_s() of step + 1, bit for bit).
  control_.Conclude(measurement_.Observe(record_.step + 1, (record_.step + 1) * scene.dt_s, team_), object_);
  return record_;
}

MissionSummary Mission::Summarize(double wall_time_s) const {
  return recorder_.Summarize(control_.Outcome(), team_, object_, wall_time_s);
}

}  // namespace caging
