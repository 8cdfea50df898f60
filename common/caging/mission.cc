#include "caging/mission.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

namespace caging {

namespace {

constexpr double kInfinity = std::numeric_limits<double>::infinity();

TaskContext MakeContext(const ProximityTable& proximity, const Scene& scene, const Eigen::Vector2d& object) {
  TaskContext context;
  context.proximity = &proximity;
  context.object_position = object;
  context.object_radius_m = scene.object.radius_m;
  return context;
}

ProximityTable MakeProximityTable(const Scene& scene) {
  ProximityTable table;
  table.Resize(scene.robots(), static_cast<int>(scene.obstacles.size()));
  return table;
}

std::string Describe(double time_s, const std::string& what) {
  std::ostringstream s;
  s << what << " at t=" << time_s << " s";
  return s.str();
}

// The minimum of the rows' errors that involve robot i.
void PerRobotMinimum(const TaskRows& rows, int robots, Eigen::VectorXd* out) {
  out->setConstant(robots, kInfinity);
  for (int r = 0; r < rows.count; ++r) {
    for (int who : {rows.robot(r), rows.partner(r)}) {
      if (who >= 0) (*out)(who) = std::min((*out)(who), rows.e(r));
    }
  }
}

}  // namespace

NumericalFault::NumericalFault(long step, double time_s, const std::string& quantity)
    : std::runtime_error("non-finite " + quantity + " at step " + std::to_string(step) + " (t=" +
                         std::to_string(time_s) + " s)"),
      step_(step),
      quantity_(quantity) {}

Mission::Mission(const Scene& scene, AgentKind agent, std::uint64_t seed)
    : scene_(scene),
      agent_kind_(agent),
      seed_(seed),
      model_(scene.robot),
      obstacles_(scene.obstacles, scene.obstacle_height_m),
      proximity_(MakeProximityTable(scene)),
      phases_(BuildPhases(scene)),
      agent_(MakeAgent(agent, scene.agent.p_stay, scene.agent.fsm_alpha_threshold, seed)),
      context_(MakeContext(proximity_, scene, scene.object_start)),
      controller_(model_, scene.robots(), scene.hierarchy, phases_, context_),
      physics_(model_, obstacles_, scene.object, scene.contact),
      oracle_(scene.object.radius_m, scene.robot.body_radius_m, scene.contact.overlap_tolerance_m, scene.robots()),
      team_(scene.robots()) {
  const int n = scene.robots();
  for (int i = 0; i < n; ++i) team_.q.segment<3>(3 * i) = scene.robot_start[i];
  object_.position = scene.object_start;
  contact_force_.setZero(3 * n);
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
  min_obstacle_clearance_ = min_robot_clearance_ = min_object_clearance_ = min_obstacle_margin_ = kInfinity;
  UpdateSafety();
}

void Mission::EnterPhase(PhaseId next) {
  if (next == PhaseId::kWaiting) {
    std::vector<Eigen::Vector2d> positions;
    for (int i = 0; i < team_.robots(); ++i) positions.push_back(team_.position(i));
    parking_slot_ = AssignParking(positions, object_.position, scene_.parking, scene_.object_goal);
    Eigen::VectorXd targets(3 * team_.robots());
    for (int i = 0; i < team_.robots(); ++i) targets.segment<3>(3 * i) = scene_.parking[parking_slot_[i]];
    WaitingRegulation(phases_[static_cast<int>(PhaseId::kWaiting)])->set_targets(targets);
  }
  phase_ = next;
  entry_times_[static_cast<int>(next)] = time_s_;
}

const StepRecord& Mission::Step() {
  const PhaseStack& stack = phases_[static_cast<int>(phase_)];
  context_.object_position = object_.position;
  controller_.Compute(stack, team_, context_, contact_force_, scene_.compensate_contact_forces, &control_);

  record_.step = steps_;
  record_.time_s = time_s_;
  record_.phase = phase_;
  record_.alpha = control_.alpha;
  record_.phase_error_norm = control_.phase_error_norm;
  record_.pose = team_.q;
  record_.body_twist.resize(team_.q.size());
  for (int i = 0; i < team_.robots(); ++i) {
    record_.body_twist.segment<3>(3 * i) =
        Rotation(team_.heading(i)).transpose() * team_.qdot.segment<3>(3 * i);
  }
  record_.wrench_requested = control_.wrench_body;
  record_.wheel_torques = control_.wheel_torques;
  for (int i = 0; i < team_.robots(); ++i) {
    record_.wheel_torques.segment<3>(3 * i) = model_.ClipWheelTorques(control_.wheel_torques.segment<3>(3 * i));
  }
  record_.object = object_;
  FillTaskErrors(stack);
  CheckFinite();

  if (phase_ == PhaseId::kManipulation) {
    ++manipulation_steps_;
    if (oracle_.Check(object_.position, team_).caged) ++caged_steps_;
  }
  const PhaseId current = phase_;
  // The agent decides the transitions between the four phases; waiting is the last of them, and the mission is
  // done when its task is accomplished (ParkedAndAtRest), not by a decision.
  const bool advance = current != PhaseId::kWaiting && agent_->Advance(control_.alpha);

  physics_.Step(scene_.dt_s, control_.wheel_torques, &team_, &object_, &contact_force_);
  ++steps_;
  time_s_ = steps_ * scene_.dt_s;
  if (!team_.q.allFinite() || !team_.qdot.allFinite() || !object_.position.allFinite()) {
    throw NumericalFault(steps_, time_s_, "plant state after integration");
  }
  UpdateSafety();
  if (advance) EnterPhase(static_cast<PhaseId>(static_cast<int>(current) + 1));
  if (current == PhaseId::kWaiting && ParkedAndAtRest()) EnterPhase(PhaseId::kDone);
  return record_;
}

bool Mission::ParkedAndAtRest() const {
  for (int i = 0; i < team_.robots(); ++i) {
    const Eigen::Vector3d& slot = scene_.parking[parking_slot_[i]];
    if ((team_.position(i) - slot.head<2>()).norm() > scene_.parking_tolerance_m) return false;
    if (std::abs(WrapAngle(team_.heading(i) - slot.z())) > scene_.parking_heading_tolerance_rad) return false;
    if (team_.velocity(i).norm() > scene_.rest_speed_m_s) return false;
  }
  return true;
}

void Mission::FillTaskErrors(const PhaseStack& stack) {
  TaskErrorLog& log = record_.errors;
  const int n = team_.robots();
  log = TaskErrorLog{};
  for (const auto& task : stack.levels) {
    if (!task->in_phase_error()) continue;
    task->Evaluate(team_, context_, 0.0, &log_rows_);
    const std::string& name = task->name();
    if (name == "obstacle_avoidance") {
      log.has_obstacle = true;
      PerRobotMinimum(log_rows_, n, &log.obstacle_margin);
    } else if (name == "collision_avoidance") {
      log.has_collision = true;
      PerRobotMinimum(log_rows_, n, &log.collision_margin);
    } else if (name == "permissible_region") {
      log.has_permissible = true;
      PerRobotMinimum(log_rows_, n, &log.permissible_margin);
    } else if (name == "circle_formation") {
      log.has_circle = true;
      log.circle = log_rows_.e.head(log_rows_.count);
    } else if (name == "cooperative_regulation") {
      log.has_cooperative = true;
      log.cooperative = log_rows_.e.head<2>();
    } else if (name == "individual_regulation") {
      log.has_regulation = true;
      log.regulation = log_rows_.e.head(log_rows_.count);
    }
  }
}

void Mission::CheckFinite() const {
  const StepRecord& r = record_;
  const long step = r.step;
  auto check = [&](bool finite, const char* what) {
    if (!finite) throw NumericalFault(step, r.time_s, what);
  };
  check(std::isfinite(r.alpha) && std::isfinite(r.phase_error_norm), "phase error");
  check(r.pose.allFinite(), "robot pose");
  check(r.body_twist.allFinite(), "robot body twist");
  check(r.wrench_requested.allFinite(), "requested body wrench");
  check(r.wheel_torques.allFinite(), "wheel torques");
  check(r.object.position.allFinite() && r.object.velocity.allFinite(), "object state");
  check(contact_force_.allFinite(), "contact forces");
  // Margins are +infinity for a robot no row involves (e.g. no obstacles): only NaN is a fault there.
  auto no_nan = [](const Eigen::VectorXd& v) { return !v.array().isNaN().any(); };
  check(no_nan(r.errors.obstacle_margin) && no_nan(r.errors.collision_margin) &&
            no_nan(r.errors.permissible_margin) && r.errors.circle.allFinite() &&
            r.errors.cooperative.allFinite() && r.errors.regulation.allFinite(),
        "task error");
}

void Mission::UpdateSafety() {
  // The proximities of the new state: what the next period's controller reads, and the clearances checked here.
  obstacles_.QueryAll(team_, &proximity_);
  const int n = team_.robots();
  const double r = scene_.robot.body_radius_m;
  double d_M = 0;
  switch (phase_) {
    case PhaseId::kFormation: d_M = scene_.formation.obstacle.params.min_distance_m; break;
    case PhaseId::kGrip: d_M = scene_.grip.obstacle.params.min_distance_m; break;
    case PhaseId::kManipulation: d_M = scene_.manipulation.obstacle.params.min_distance_m; break;
    default: d_M = scene_.waiting.obstacle.params.min_distance_m; break;
  }
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector2d p = team_.position(i);
    for (int k = 0; k < obstacles_.size(); ++k) {
      const double d = proximity_.at(i, k).distance_m;
      min_obstacle_clearance_ = std::min(min_obstacle_clearance_, d - r);
      min_obstacle_margin_ = std::min(min_obstacle_margin_, d - d_M);
    }
    for (int j = i + 1; j < n; ++j) {
      min_robot_clearance_ = std::min(min_robot_clearance_, (p - team_.position(j)).norm() - 2 * r);
    }
    min_object_clearance_ = std::min(min_object_clearance_, (p - object_.position).norm() - r - scene_.object.radius_m);
  }
}

MissionSummary Mission::Summarize(double wall_time_s) const {
  MissionSummary s;
  s.scene = scene_.name;
  s.agent = agent_kind_;
  s.seed = seed_;
  s.robots = team_.robots();
  s.sim_time_s = time_s_;
  s.steps = steps_;
  s.wall_time_s = wall_time_s;
  s.phase_entry_times_s = entry_times_;
  s.final_object_error_m = (object_.position - scene_.object_goal).norm();
  double parking_error = 0;
  for (int i = 0; i < team_.robots(); ++i) {
    parking_error = std::max(parking_error, (team_.position(i) - scene_.parking[parking_slot_[i]].head<2>()).norm());
  }
  s.final_parking_error_m = parking_error;
  s.min_robot_obstacle_clearance_m = min_obstacle_clearance_;
  s.min_robot_robot_clearance_m = min_robot_clearance_;
  s.min_robot_object_clearance_m = min_object_clearance_;
  s.min_obstacle_margin_m = min_obstacle_margin_;
  s.manipulation_steps = manipulation_steps_;
  s.caged_fraction_in_manipulation =
      manipulation_steps_ > 0 ? static_cast<double>(caged_steps_) / manipulation_steps_ : 0.0;

  if (phase_ != PhaseId::kDone) s.failures.push_back(Describe(time_s_, "mission not finished (in phase " + std::string(PhaseName(phase_)) + ")"));
  for (int p = 1; p <= kPhaseCount; ++p) {
    if (entry_times_[p] && entry_times_[p - 1] && *entry_times_[p] < *entry_times_[p - 1]) {
      s.failures.push_back("phases entered out of order");
    }
  }
  if (s.final_object_error_m > scene_.goal_tolerance_m) s.failures.push_back("object not at its goal");
  if (s.final_parking_error_m > scene_.parking_tolerance_m) s.failures.push_back("robots not at their parking poses");
  if (s.min_robot_obstacle_clearance_m < 0) s.failures.push_back("a robot penetrated an obstacle");
  if (s.min_robot_robot_clearance_m < 0) s.failures.push_back("two robots penetrated each other");
  if (s.min_obstacle_margin_m < -scene_.obstacle_clearance_tolerance_m) {
    s.failures.push_back("obstacle clearance fell below d_M by more than the tolerance");
  }
  if (manipulation_steps_ == 0 || caged_steps_ != manipulation_steps_) {
    s.failures.push_back("object not caged at every step of the manipulation phase");
  }
  s.success = s.failures.empty();
  return s;
}

}  // namespace caging
