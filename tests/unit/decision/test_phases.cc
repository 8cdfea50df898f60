// Unit tests of the phase stacks (phases.h): Table 2 of the paper built from the shipped paper scene, the parking
// assignment and the phase names.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <numeric>
#include <random>
#include <string>
#include <typeinfo>
#include <vector>

#include "caging/io/config.h"
#include "caging/mission/mission_control.h"
#include "caging/model/obstacles.h"
#include "caging/decision/phases.h"
#include "caging/control/tasks.h"
#include "test_files.h"

namespace caging {
namespace {

using testing::ConfigPath;

const Scene& PaperScene() {
  static const Scene scene = LoadScene(ConfigPath("paper_scene.textproto"));
  return scene;
}

template <typename T>
bool Is(const std::unique_ptr<Task>& task) {
  return dynamic_cast<const T*>(task.get()) != nullptr;
}

// The rows a task writes for a state, with every row present.
TaskRows Rows(const Task& task, const TeamState& s, const TaskContext& ctx) {
  TaskRows rows;
  rows.Reserve(task.MaxRows(s.robots(), ctx), 3 * s.robots());
  task.Evaluate(s, ctx, 0.0, &rows);
  return rows;
}

double Angle(const Eigen::Vector2d& v) { return std::atan2(v.y(), v.x()); }

// Robot indices sorted by angle about `centre`.
std::vector<int> AngularOrder(const std::vector<Eigen::Vector2d>& points, const Eigen::Vector2d& centre) {
  std::vector<int> order(points.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(),
            [&](int a, int b) { return Angle(points[a] - centre) < Angle(points[b] - centre); });
  return order;
}

double Cost(const std::vector<Eigen::Vector2d>& robots, const std::vector<Eigen::Vector3d>& slots,
            const std::vector<int>& slot_of) {
  double cost = 0;
  for (size_t i = 0; i < robots.size(); ++i) cost += (robots[i] - slots[slot_of[i]].head<2>()).squaredNorm();
  return cost;
}

TEST(Phases, PaperSceneGivesTable2) {
  const Scene& scene = PaperScene();
  const std::vector<PhaseStack> phases = BuildPhases(scene);
  ASSERT_EQ(phases.size(), 4u);
  EXPECT_EQ(phases[0].id, PhaseId::kFormation);
  EXPECT_EQ(phases[1].id, PhaseId::kGrip);
  EXPECT_EQ(phases[2].id, PhaseId::kManipulation);
  EXPECT_EQ(phases[3].id, PhaseId::kWaiting);
  for (int p : {0, 1}) {
    const auto& l = phases[p].levels;
    ASSERT_EQ(l.size(), 4u) << p;
    EXPECT_TRUE(Is<ObstacleAvoidanceTask>(l[0]));
    EXPECT_TRUE(Is<CollisionAvoidanceTask>(l[1]));
    EXPECT_TRUE(Is<CircleFormationTask>(l[2]));
    EXPECT_TRUE(Is<DampingTask>(l[3]));
  }
  {
    const auto& l = phases[2].levels;
    ASSERT_EQ(l.size(), 5u);
    EXPECT_TRUE(Is<ObstacleAvoidanceTask>(l[0]));
    EXPECT_TRUE(Is<CollisionAvoidanceTask>(l[1]));
    EXPECT_TRUE(Is<PermissibleRegionTask>(l[2]));
    EXPECT_TRUE(Is<CooperativeRegulationTask>(l[3]));
    EXPECT_TRUE(Is<DampingTask>(l[4]));
  }
  {
    const auto& l = phases[3].levels;
    ASSERT_EQ(l.size(), 4u);
    EXPECT_TRUE(Is<ObstacleAvoidanceTask>(l[0]));
    EXPECT_TRUE(Is<CollisionAvoidanceTask>(l[1]));
    EXPECT_TRUE(Is<IndividualRegulationTask>(l[2]));
    EXPECT_TRUE(Is<DampingTask>(l[3]));
  }
  // Kinds: avoidance and the permissible region are inequalities, the rest equalities; the damping is no part
  // of the phase error.
  for (const PhaseStack& phase : phases) {
    for (const auto& task : phase.levels) {
      const bool inequality = Is<ObstacleAvoidanceTask>(task) || Is<CollisionAvoidanceTask>(task) ||
                              Is<PermissibleRegionTask>(task);
      EXPECT_EQ(task->kind(), inequality ? Task::Kind::kInequality : Task::Kind::kEquality) << task->name();
      EXPECT_EQ(task->in_phase_error(), !Is<DampingTask>(task)) << task->name();
    }
    EXPECT_EQ(phase.levels.back()->gains().kd, scene.null_space_damping_per_s);
  }
}

TEST(Phases, StacksCarryTheScenesParameters) {
  const Scene& scene = PaperScene();
  std::vector<PhaseStack> phases = BuildPhases(scene);
  const ObstacleField field(scene.obstacles, scene.obstacle_height_m);
  ProximityTable proximity;
  proximity.Resize(scene.robots(), field.size());
  TaskContext ctx;
  ctx.proximity = &proximity;
  ctx.object_position = scene.object_start;
  ctx.object_radius_m = scene.object.radius_m;
  const int n = scene.robots();
  // The object is avoided as an obstacle in formation, grip and waiting, not in manipulation (robots push it).
  EXPECT_EQ(phases[0].levels[0]->MaxRows(n, ctx), n * (field.size() + 1));
  EXPECT_EQ(phases[1].levels[0]->MaxRows(n, ctx), n * (field.size() + 1));
  EXPECT_EQ(phases[2].levels[0]->MaxRows(n, ctx), n * field.size());
  EXPECT_EQ(phases[3].levels[0]->MaxRows(n, ctx), n * (field.size() + 1));
  // Each stack's collision task has its phase's minimum distance (formation and waiting absolute, grip and
  // manipulation chord-relative in the paper scene).
  TeamState s(n);
  for (int i = 0; i < n; ++i) s.q.segment<2>(3 * i) = Eigen::Vector2d(3.0 * i, 40.0);
  const double chord = 2 * scene.formation_radius_m * std::sin(M_PI / n);
  EXPECT_NEAR(Rows(*phases[0].levels[1], s, ctx).e(0), 3.0 - scene.formation.collision.params.min_distance_m, 1e-12);
  EXPECT_NEAR(Rows(*phases[1].levels[1], s, ctx).e(0), 3.0 - scene.grip.collision.params.min_distance_m, 1e-12);
  EXPECT_NEAR(Rows(*phases[2].levels[1], s, ctx).e(0), 3.0 - scene.manipulation.collision.params.min_distance_m,
              1e-12);
  EXPECT_NEAR(Rows(*phases[3].levels[1], s, ctx).e(0), 3.0 - scene.waiting.collision.params.min_distance_m, 1e-12);
  EXPECT_NEAR(scene.grip.collision.params.min_distance_m, 0.98 * chord, 1e-12);
  EXPECT_NE(scene.formation.collision.params.min_distance_m, scene.grip.collision.params.min_distance_m);
  // The activation too: the rows' f equals the tanh of the phase's own d_f and gamma.
  const InequalityParams& grip = scene.grip.collision.params;
  EXPECT_NEAR(Rows(*phases[1].levels[1], s, ctx).activation(0),
              0.5 + 0.5 * std::tanh(grip.gamma_per_m * (3.0 - grip.activation_distance_m)), 1e-12);
  // The circle is the formation radius about the object: a robot on it has zero error.
  TeamState on_circle(n);
  for (int i = 0; i < n; ++i) {
    const double a = 2 * M_PI * i / n;
    on_circle.q.segment<2>(3 * i) = scene.object_start + scene.formation_radius_m * Eigen::Vector2d(std::cos(a), std::sin(a));
  }
  EXPECT_LT(Rows(*phases[0].levels[2], on_circle, ctx).e.cwiseAbs().maxCoeff(), 1e-12);
  // Cooperative regulation to the goal: the centroid of that circle is the object's start.
  const TaskRows coop = Rows(*phases[2].levels[3], on_circle, ctx);
  EXPECT_LT((coop.e.head<2>() - (scene.object_start - scene.object_goal)).norm(), 1e-12);
  // Waiting: the regulation targets are the parking poses, in order, until AssignParking says otherwise.
  IndividualRegulationTask* regulation = WaitingRegulation(phases[3]);
  ASSERT_NE(regulation, nullptr);
  EXPECT_EQ(regulation, phases[3].levels[2].get());
  ASSERT_EQ(regulation->targets().size(), 3 * n);
  for (int i = 0; i < n; ++i) EXPECT_EQ(regulation->targets().segment<3>(3 * i), scene.parking[i]);
  EXPECT_EQ(WaitingRegulation(phases[0]), nullptr);
}

TEST(Phases, AssignParkingHandMadeExample) {
  // Robots at 0, 90, 180, 270 degrees about the object; slots at 30, 120, 210, 300 degrees about a goal far to the
  // right, listed out of order. The best rotation sends each robot to the slot 30 degrees ahead of it.
  const Eigen::Vector2d object(0, 0), goal(20, 0);
  auto at = [](const Eigen::Vector2d& c, double deg) {
    return Eigen::Vector2d(c + 2.5 * Eigen::Vector2d(std::cos(deg * M_PI / 180), std::sin(deg * M_PI / 180)));
  };
  const std::vector<Eigen::Vector2d> robots = {at(object, 0), at(object, 90), at(object, 180), at(object, 270)};
  std::vector<Eigen::Vector3d> slots;
  for (double deg : {120.0, 300.0, 30.0, 210.0}) {
    const Eigen::Vector2d p = at(goal, deg);
    slots.emplace_back(p.x(), p.y(), 0.1 * deg);
  }
  const std::vector<int> slot_of = AssignParking(robots, object, slots, goal);
  EXPECT_EQ(slot_of, (std::vector<int>{2, 0, 3, 1}));
}

TEST(Phases, AssignParkingIsTheCheapestOrderPreservingRotation) {
  std::mt19937 rng(71);
  std::uniform_real_distribution<double> angle(-M_PI, M_PI), radius(2.0, 3.0), place(-10, 10);
  for (int trial = 0; trial < 200; ++trial) {
    const int n = 3 + trial % 4;
    const Eigen::Vector2d object(place(rng), place(rng)), goal(place(rng), place(rng));
    std::vector<Eigen::Vector2d> robots, slot_points;
    std::vector<Eigen::Vector3d> slots;
    for (int i = 0; i < n; ++i) {
      const double a = angle(rng), b = angle(rng);
      robots.push_back(object + radius(rng) * Eigen::Vector2d(std::cos(a), std::sin(a)));
      slot_points.push_back(goal + radius(rng) * Eigen::Vector2d(std::cos(b), std::sin(b)));
      slots.emplace_back(slot_points.back().x(), slot_points.back().y(), 0.0);
    }
    const std::vector<int> slot_of = AssignParking(robots, object, slots, goal);
    ASSERT_EQ(static_cast<int>(slot_of.size()), n);
    // A permutation.
    std::vector<int> sorted = slot_of;
    std::sort(sorted.begin(), sorted.end());
    std::vector<int> identity(n);
    std::iota(identity.begin(), identity.end(), 0);
    ASSERT_EQ(sorted, identity);
    // Cyclic order kept: the k-th robot by angle gets the (k + shift)-th slot by angle, for one shift.
    const std::vector<int> robot_order = AngularOrder(robots, object), slot_order = AngularOrder(slot_points, goal);
    std::vector<int> slot_rank(n);
    for (int k = 0; k < n; ++k) slot_rank[slot_order[k]] = k;
    const int shift = slot_rank[slot_of[robot_order[0]]];
    for (int k = 0; k < n; ++k) EXPECT_EQ(slot_rank[slot_of[robot_order[k]]], (k + shift) % n) << trial;
    // No other rotation is cheaper.
    const double cost = Cost(robots, slots, slot_of);
    for (int other = 0; other < n; ++other) {
      std::vector<int> rotated(n);
      for (int k = 0; k < n; ++k) rotated[robot_order[k]] = slot_order[(k + other) % n];
      EXPECT_LE(cost, Cost(robots, slots, rotated) + 1e-9) << trial;
    }
  }
}

TEST(Phases, Names) {
  EXPECT_STREQ(PhaseName(PhaseId::kFormation), "formation");
  EXPECT_STREQ(PhaseName(PhaseId::kGrip), "grip");
  EXPECT_STREQ(PhaseName(PhaseId::kManipulation), "manipulation");
  EXPECT_STREQ(PhaseName(PhaseId::kWaiting), "waiting");
  EXPECT_STREQ(PhaseName(PhaseId::kDone), "done");
}

// A held period (a participant missing in the distributed system) runs no control and decides nothing: the record
// says so, the clock still advances, the phase stays. Resume takes over another coordinator's mission as it was.
TEST(MissionControl, HeldPeriodAdvancesTheClockAndDecidesNothing) {
  const Scene& scene = PaperScene();
  MissionControl control(scene, AgentKind::kFsm, 1);
  TeamState team(scene.robots());
  for (int i = 0; i < scene.robots(); ++i) team.q.segment<3>(3 * i) = scene.robot_start[i];
  ObjectState object;
  object.position = scene.object_start;
  StepRecord record;
  control.Hold(&record);
  EXPECT_TRUE(record.held);
  EXPECT_EQ(record.step, 0);
  EXPECT_EQ(record.phase, PhaseId::kFormation);
  EXPECT_EQ(record.wheel_torques.size(), 3 * scene.robots());
  EXPECT_EQ(record.wheel_torques.norm(), 0.0);
  EXPECT_FALSE(record.errors.has_circle);
  control.Conclude(team, object);
  EXPECT_EQ(control.steps(), 1);
  EXPECT_EQ(control.phase(), PhaseId::kFormation);
}

TEST(MissionControl, ResumeTakesTheClockPhaseEntryTimesAndParkingSlots) {
  const Scene& scene = PaperScene();
  MissionControl control(scene, AgentKind::kDtmc, 1);
  MissionOutcome outcome;
  outcome.steps = 3000;
  outcome.phase = PhaseId::kWaiting;
  outcome.entry_times_s = {0.0, 15.0, 18.0, 29.5, std::nullopt};
  outcome.parking_slots = {2, 0, 1};
  control.Resume(outcome);
  EXPECT_EQ(control.steps(), 3000);
  EXPECT_DOUBLE_EQ(control.time_s(), 30.0);
  EXPECT_EQ(control.phase(), PhaseId::kWaiting);
  EXPECT_EQ(control.parking_slots(), outcome.parking_slots);
  EXPECT_EQ(control.entry_times(), outcome.entry_times_s);
  // The waiting phase regulates each robot to its resumed slot: a robot at its slot, at rest, has no error.
  TeamState team(scene.robots());
  for (int i = 0; i < scene.robots(); ++i) team.q.segment<3>(3 * i) = scene.parking[outcome.parking_slots[i]];
  ObjectState object;
  object.position = scene.object_goal;
  ProximityTable proximity;
  proximity.Resize(scene.robots(), static_cast<int>(scene.obstacles.size()));
  ObstacleField(scene.obstacles, scene.obstacle_height_m).QueryAll(team, &proximity);
  StepRecord record;
  control.Control(team, object, proximity, Eigen::VectorXd::Zero(3 * scene.robots()), &record);
  ASSERT_TRUE(record.errors.has_regulation);
  EXPECT_LT(record.errors.regulation.norm(), 1e-12);
  control.Conclude(team, object);
  EXPECT_EQ(control.phase(), PhaseId::kDone);  // parked and at rest: done
}

// A standby that takes over within a period (the leader ran its control there and went before closing it)
// closes the period as the leader would have: the phase decided there is entered, at the same time, and on entering
// waiting the parking slots come from the state the period ended in. Both then run the same control.
TEST(MissionControl, ResumeWithinAPeriodEntersThePhaseDecidedThere) {
  Scene scene = PaperScene();
  scene.agent.fsm_alpha_threshold = std::numeric_limits<double>::infinity();  // the FSM advances every period
  const int n = scene.robots();
  ASSERT_GE(n, 2);
  ObjectState object;
  object.position = scene.object_start;
  TeamState team(n);
  for (int i = 0; i < n; ++i) team.q.segment<3>(3 * i) = scene.robot_start[i];
  // Where the period ends: every robot at the parking slot of the next robot, so that the assignment is no identity.
  TeamState after(n);
  std::vector<int> shifted(n);
  for (int i = 0; i < n; ++i) {
    shifted[i] = (i + 1) % n;
    after.q.segment<3>(3 * i) = scene.parking[shifted[i]];
  }
  ProximityTable proximity;
  proximity.Resize(n, static_cast<int>(scene.obstacles.size()));
  ObstacleField(scene.obstacles, scene.obstacle_height_m).QueryAll(team, &proximity);
  const Eigen::VectorXd no_contact = Eigen::VectorXd::Zero(3 * n);

  for (const PhaseId from : {PhaseId::kFormation, PhaseId::kManipulation}) {
    SCOPED_TRACE(PhaseName(from));
    MissionOutcome at;
    at.steps = 500;
    at.phase = from;
    at.entry_times_s = {0.0, 1.0, 2.0, std::nullopt, std::nullopt};
    for (int i = 0; i < n; ++i) at.parking_slots.push_back(i);
    MissionControl leader(scene, AgentKind::kFsm, 1);
    leader.Resume(at);
    StepRecord record;
    leader.Control(team, object, proximity, no_contact, &record);
    const PhaseId decided = leader.decided_phase();
    ASSERT_EQ(static_cast<int>(decided), static_cast<int>(from) + 1);

    MissionControl standby(scene, AgentKind::kFsm, 7);
    standby.ResumeWithinPeriod(leader.Outcome(), decided);
    EXPECT_EQ(standby.phase(), from) << "the decision takes effect when the period is closed";
    leader.Conclude(after, object);
    standby.Conclude(after, object);
    EXPECT_EQ(standby.phase(), decided);
    EXPECT_EQ(standby.steps(), 501);
    EXPECT_EQ(standby.entry_times(), leader.entry_times());
    ASSERT_TRUE(standby.entry_times()[static_cast<int>(decided)]);
    EXPECT_DOUBLE_EQ(*standby.entry_times()[static_cast<int>(decided)], 5.01);
    EXPECT_EQ(standby.parking_slots(), leader.parking_slots());
    if (decided == PhaseId::kWaiting) {
      EXPECT_EQ(standby.parking_slots(), shifted);
    }

    StepRecord next_leader, next_standby;
    leader.Control(after, object, proximity, no_contact, &next_leader);
    standby.Control(after, object, proximity, no_contact, &next_standby);
    EXPECT_EQ(next_standby.phase, decided);
    EXPECT_EQ(next_standby.wheel_torques, next_leader.wheel_torques);
  }
}

}  // namespace
}  // namespace caging
