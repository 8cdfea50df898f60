#include "caging/mission/mission_control.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace caging {

namespace {

// The minimum of the rows' errors that involve robot i (+infinity where none does).
void PerRobotMinimum(const TaskRows& rows, int robots, Eigen::VectorXd* out) {
  out->setConstant(robots, std::numeric_limits<double>::infinity());
  for (int r = 0; r < rows.count; ++r) {
    for (int who : {rows.robot(r), rows.partner(r)}) {
      if (who >= 0) (*out)(who) = std::min((*out)(who), rows.e(r));
    }
  }
}

ProximityTable EmptyTable(const Scene& scene) {
  ProximityTable table;
  table.Resize(scene.robots(), static_cast<int>(scene.obstacles.size()));
  return table;
}

TaskContext ContextFor(const ProximityTable& proximity, const Scene& scene) {
  TaskContext context;
  context.proximity = &proximity;
  context.object_position = scene.object_start;
  context.object_radius_m = scene.object.radius_m;
  return context;
}

}  // namespace

MissionControl::MissionControl(const Scene& scene, AgentKind agent, std::uint64_t seed)
    : scene_(scene),
      agent_kind_(agent),
      seed_(seed),
      model_(scene.robot),
      phases_(BuildPhases(scene)),
      agent_(MakeAgent(agent, scene.agent.p_stay, scene.agent.fsm_alpha_threshold, seed)),
      sizes_(EmptyTable(scene)),
      context_(ContextFor(sizes_, scene)),
      controller_(model_, scene.robots(), scene.hierarchy, TaskStacksOf(phases_), context_) {
  const int n = scene.robots();
  control_.wrench_body.setZero(3 * n);
  control_.wheel_torques.setZero(3 * n);
  int max_rows = 0;
  for (const PhaseStack& phase : phases_) {
    for (const auto& task : phase.levels) max_rows = std::max(max_rows, task->MaxRows(n, context_));
  }
  log_rows_.Reserve(max_rows, 3 * n);
  parking_slot_.resize(n);
  for (int i = 0; i < n; ++i) parking_slot_[i] = i;
  entry_times_[0] = 0.0;
}

MissionOutcome MissionControl::Outcome() const {
  MissionOutcome outcome;
  CopyOutcomeTo(&outcome);
  return outcome;
}

void MissionControl::CopyOutcomeTo(MissionOutcome* into) const {
  into->agent = agent_kind_;
  into->seed = seed_;
  into->steps = steps_;
  into->time_s = time_s();
  into->phase = phase_;
  into->entry_times_s = entry_times_;
  into->parking_slots.assign(parking_slot_.begin(), parking_slot_.end());
}

bool MissionControl::finished() const {
  return phase_ == PhaseId::kDone || time_s() >= scene_.max_sim_time_s - 0.5 * scene_.dt_s;
}

const ControlOutput& MissionControl::Control(const TeamState& team, const ObjectState& object,
                                             const ProximityTable& proximity, const Eigen::VectorXd& contact_force,
                                             StepRecord* record) {
  const PhaseStack& stack = phases_[static_cast<int>(phase_)];
  context_.proximity = &proximity;
  context_.object_position = object.position;
  controller_.Compute(stack.levels, team, context_, contact_force, scene_.compensate_contact_forces, &control_);
  alpha_ = PhaseMeasure(control_.phase_error_norm);
  record->step = steps_;
  record->time_s = time_s();
  record->phase = phase_;
  record->alpha = alpha_;
  record->phase_error_norm = control_.phase_error_norm;
  record->wrench_requested = control_.wrench_body;
  record->wheel_torques = control_.wheel_torques;
  record->held = false;
  FillTaskErrors(stack, team, &record->errors);
  // Waiting is left when its task is done, not by a decision (see the header).
  decided_ = phase_;
  if (phase_ != PhaseId::kWaiting) {
    DecisionInput in;
    in.phase = static_cast<int>(phase_);
    in.alpha = alpha_;
    in.error_norm = control_.phase_error_norm;
    // Going back is possible from grip and manipulation. Not from waiting: its own motion, to parking slots
    // outside the permissible region, undoes the manipulation's configuration by design, so the manipulation's
    // error growing there is no evidence of a premature transition.
    if (agent_->uses_previous_phase() && (phase_ == PhaseId::kGrip || phase_ == PhaseId::kManipulation)) {
      const PhaseId previous = static_cast<PhaseId>(in.phase - 1);
      in.previous_error_norm = PhaseErrorNorm(previous, team, object, proximity);
    }
    const Decision decision = agent_->Decide(in);
    if (decision == Decision::kAdvance) decided_ = static_cast<PhaseId>(in.phase + 1);
    if (decision == Decision::kBack && in.phase > 0) decided_ = static_cast<PhaseId>(in.phase - 1);
  }
  return control_;
}

void MissionControl::Conclude(const TeamState& team, const ObjectState& object) {
  const PhaseId current = phase_;
  ++steps_;
  if (decided_ != current) {
    if (static_cast<int>(decided_) < static_cast<int>(current)) ++back_transitions_;
    EnterPhase(decided_, team, object);
  }
  if (current == PhaseId::kWaiting && ParkedAndAtRest(team)) EnterPhase(PhaseId::kDone, team, object);
  decided_ = phase_;
}

double MissionControl::PhaseErrorNorm(PhaseId phase, const TeamState& team, const ObjectState& object,
                                      const ProximityTable& proximity) {
  const PhaseStack& stack = phases_[static_cast<int>(phase)];
  TaskContext context = context_;
  context.proximity = &proximity;
  context.object_position = object.position;
  double error_sq = 0;
  for (const auto& task : stack.levels) {
    if (!task->in_phase_error()) continue;
    task->Evaluate(team, context, scene_.hierarchy.min_activation, &log_rows_);
    error_sq += PhaseErrorShare(*task, log_rows_);
  }
  return std::sqrt(error_sq);
}

void MissionControl::Hold(StepRecord* record) {
  record->step = steps_;
  record->time_s = time_s();
  record->phase = phase_;
  record->alpha = alpha_;
  record->phase_error_norm = control_.phase_error_norm;
  record->wrench_requested.setZero(3 * scene_.robots());
  record->wheel_torques.setZero(3 * scene_.robots());
  record->errors.Clear();
  record->held = true;
  decided_ = phase_;
}

void MissionControl::Resume(const MissionOutcome& outcome) {
  steps_ = outcome.steps;
  phase_ = outcome.phase;
  entry_times_ = outcome.entry_times_s;
  if (static_cast<int>(outcome.parking_slots.size()) == scene_.robots()) parking_slot_ = outcome.parking_slots;
  Eigen::VectorXd targets(3 * scene_.robots());
  for (int i = 0; i < scene_.robots(); ++i) targets.segment<3>(3 * i) = scene_.parking[parking_slot_[i]];
  WaitingRegulation(phases_[static_cast<int>(PhaseId::kWaiting)])->set_targets(targets);
  decided_ = phase_;
}

void MissionControl::ResumeWithinPeriod(const MissionOutcome& outcome, PhaseId decided) {
  Resume(outcome);
  decided_ = decided;
}

void MissionControl::EnterPhase(PhaseId next, const TeamState& team, const ObjectState& object) {
  if (next == PhaseId::kWaiting) {
    std::vector<Eigen::Vector2d> positions;
    for (int i = 0; i < team.robots(); ++i) positions.push_back(team.position(i));
    parking_slot_ = AssignParking(positions, object.position, scene_.parking, scene_.object_goal);
    Eigen::VectorXd targets(3 * team.robots());
    for (int i = 0; i < team.robots(); ++i) targets.segment<3>(3 * i) = scene_.parking[parking_slot_[i]];
    WaitingRegulation(phases_[static_cast<int>(PhaseId::kWaiting)])->set_targets(targets);
  }
  phase_ = next;
  entry_times_[static_cast<int>(next)] = time_s();
}

bool MissionControl::ParkedAndAtRest(const TeamState& team) const {
  for (int i = 0; i < team.robots(); ++i) {
    const Eigen::Vector3d& slot = scene_.parking[parking_slot_[i]];
    if ((team.position(i) - slot.head<2>()).norm() > scene_.parking_tolerance_m) return false;
    if (std::abs(WrapAngle(team.heading(i) - slot.z())) > scene_.parking_heading_tolerance_rad) return false;
    if (team.velocity(i).norm() > scene_.rest_speed_m_s) return false;
  }
  return true;
}

void MissionControl::FillTaskErrors(const PhaseStack& stack, const TeamState& team, TaskErrorLog* log) {
  const int n = team.robots();
  if (log->regulation.size() != 3 * n) log->Resize(n);  // once per record: then no period's log allocates
  log->Clear();
  for (const auto& task : stack.levels) {
    if (!task->in_phase_error()) continue;
    task->Evaluate(team, context_, 0.0, &log_rows_);
    const std::string& name = task->name();
    if (name == "obstacle_avoidance") {
      log->has_obstacle = true;
      PerRobotMinimum(log_rows_, n, &log->obstacle_margin);
    } else if (name == "collision_avoidance") {
      log->has_collision = true;
      PerRobotMinimum(log_rows_, n, &log->collision_margin);
    } else if (name == "permissible_region") {
      log->has_permissible = true;
      PerRobotMinimum(log_rows_, n, &log->permissible_margin);
    } else if (name == "circle_formation") {
      log->has_circle = true;
      log->circle = log_rows_.e.head(log_rows_.count);
    } else if (name == "cooperative_regulation") {
      log->has_cooperative = true;
      log->cooperative = log_rows_.e.head<2>();
    } else if (name == "individual_regulation") {
      log->has_regulation = true;
      log->regulation = log_rows_.e.head(log_rows_.count);
    }
  }
}

}  // namespace caging
