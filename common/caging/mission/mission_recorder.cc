#include "caging/mission/mission_recorder.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "caging/model/robot_model.h"

namespace caging {

namespace {

constexpr double kInfinity = std::numeric_limits<double>::infinity();

double ObstacleMinimum(const Scene& scene, PhaseId phase) {
  switch (phase) {
    case PhaseId::kFormation: return scene.formation.obstacle.params.min_distance_m;
    case PhaseId::kGrip: return scene.grip.obstacle.params.min_distance_m;
    case PhaseId::kManipulation: return scene.manipulation.obstacle.params.min_distance_m;
    default: return scene.waiting.obstacle.params.min_distance_m;
  }
}

}  // namespace

void FillStateRecord(const TeamState& team, const ObjectState& object, StepRecord* record) {
  record->pose = team.q;
  record->body_twist.resize(team.q.size());
  for (int i = 0; i < team.robots(); ++i) {
    record->body_twist.segment<3>(3 * i) = Rotation(team.heading(i)).transpose() * team.qdot.segment<3>(3 * i);
  }
  record->object = object;
}

MissionRecorder::MissionRecorder(const Scene& scene)
    : scene_(scene),
      oracle_(scene.object.radius_m, scene.robot.body_radius_m, scene.contact.overlap_tolerance_m, scene.robots()),
      min_obstacle_clearance_(kInfinity),
      min_robot_clearance_(kInfinity),
      min_object_clearance_(kInfinity),
      min_obstacle_margin_(kInfinity) {}

void MissionRecorder::ObserveState(const TeamState& team, const ObjectState& object, const ProximityTable& proximity,
                                   PhaseId phase) {
  const int n = team.robots();
  const double r = scene_.robot.body_radius_m;
  const double d_M = ObstacleMinimum(scene_, phase);
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector2d p = team.position(i);
    for (int k = 0; k < proximity.obstacles(); ++k) {
      const double d = proximity.at(i, k).distance_m;
      min_obstacle_clearance_ = std::min(min_obstacle_clearance_, d - r);
      min_obstacle_margin_ = std::min(min_obstacle_margin_, d - d_M);
    }
    for (int j = i + 1; j < n; ++j) {
      min_robot_clearance_ = std::min(min_robot_clearance_, (p - team.position(j)).norm() - 2 * r);
    }
    min_object_clearance_ =
        std::min(min_object_clearance_, (p - object.position).norm() - r - scene_.object.radius_m);
  }
}

void MissionRecorder::ObservePeriod(const TeamState& team, const ObjectState& object, PhaseId phase) {
  if (phase != PhaseId::kManipulation) return;
  ++manipulation_steps_;
  if (oracle_.Check(object.position, team).caged) ++caged_steps_;
}

MissionSummary MissionRecorder::Figures(const MissionOutcome& outcome, int robots, double wall_time_s) const {
  MissionSummary s;
  s.scene = scene_.name;
  s.agent = outcome.agent;
  s.seed = outcome.seed;
  s.robots = robots;
  s.sim_time_s = outcome.time_s;
  s.steps = outcome.steps;
  s.recorded_steps = outcome.steps;
  s.wall_time_s = wall_time_s;
  s.phase_entry_times_s = outcome.entry_times_s;
  s.min_robot_obstacle_clearance_m = min_obstacle_clearance_;
  s.min_robot_robot_clearance_m = min_robot_clearance_;
  s.min_robot_object_clearance_m = min_object_clearance_;
  s.min_obstacle_margin_m = min_obstacle_margin_;
  s.manipulation_steps = manipulation_steps_;
  s.caged_fraction_in_manipulation =
      manipulation_steps_ > 0 ? static_cast<double>(caged_steps_) / manipulation_steps_ : 0.0;
  return s;
}

void MissionRecorder::AddPhaseOrderFailure(const MissionOutcome& outcome, MissionSummary* s) const {
  const auto& entries = outcome.entry_times_s;
  for (int p = 1; p <= kPhaseCount; ++p) {
    if (entries[p] && entries[p - 1] && *entries[p] < *entries[p - 1]) {
      s->failures.push_back("phases entered out of order");
    }
  }
}

void MissionRecorder::AddClearanceFailures(MissionSummary* s) const {
  if (s->min_robot_obstacle_clearance_m < 0) s->failures.push_back("a robot penetrated an obstacle");
  if (s->min_robot_robot_clearance_m < 0) s->failures.push_back("two robots penetrated each other");
  if (s->min_obstacle_margin_m < -scene_.obstacle_clearance_tolerance_m) {
    s->failures.push_back("obstacle clearance fell below d_M by more than the tolerance");
  }
}

MissionSummary MissionRecorder::Summarize(const MissionOutcome& outcome, const TeamState& team,
                                          const ObjectState& object, double wall_time_s) const {
  MissionSummary s = Figures(outcome, team.robots(), wall_time_s);
  s.final_object_error_m = (object.position - scene_.object_goal).norm();
  double parking_error = 0;
  for (int i = 0; i < team.robots(); ++i) {
    const Eigen::Vector2d slot = scene_.parking[outcome.parking_slots[i]].head<2>();
    parking_error = std::max(parking_error, (team.position(i) - slot).norm());
  }
  s.final_parking_error_m = parking_error;

  if (outcome.phase != PhaseId::kDone) {
    std::ostringstream what;
    what << "mission not finished (in phase " << PhaseName(outcome.phase) << ") at t=" << outcome.time_s << " s";
    s.failures.push_back(what.str());
  }
  AddPhaseOrderFailure(outcome, &s);
  if (s.final_object_error_m > scene_.goal_tolerance_m) s.failures.push_back("object not at its goal");
  if (s.final_parking_error_m > scene_.parking_tolerance_m) s.failures.push_back("robots not at their parking poses");
  AddClearanceFailures(&s);
  if (manipulation_steps_ == 0 || caged_steps_ != manipulation_steps_) {
    s.failures.push_back("object not caged at every step of the manipulation phase");
  }
  s.success = s.failures.empty();
  return s;
}

MissionSummary MissionRecorder::SummarizeRecordedPart(const MissionOutcome& outcome, int robots, long recorded_steps,
                                                      double wall_time_s) const {
  MissionSummary s = Figures(outcome, robots, wall_time_s);
  s.recorded_steps = recorded_steps;
  s.final_object_error_m = std::numeric_limits<double>::quiet_NaN();  // not known: written as null
  s.final_parking_error_m = std::numeric_limits<double>::quiet_NaN();
  std::ostringstream what;
  if (recorded_steps < outcome.steps) {
    what << "the verdict covers only the first " << recorded_steps << " of the run's " << outcome.steps << " periods";
  } else {
    what << "the verdict covers only the " << recorded_steps << " periods recorded before the run stopped";
  }
  what << ": whether the object reached its goal, the robots parked and the object stayed caged after them "
          "is not known";
  s.failures.push_back(what.str());
  AddPhaseOrderFailure(outcome, &s);
  AddClearanceFailures(&s);
  if (caged_steps_ != manipulation_steps_) {
    s.failures.push_back("object not caged at every recorded step of the manipulation phase");
  }
  s.success = false;
  return s;
}

}  // namespace caging
