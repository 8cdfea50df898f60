// Benchmarks of the core (Google Benchmark). Run with
//   build/bin/caging-bench --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
// and read the medians. Figures are recorded in docs/benchmarks.md.
//
// - ControlStep: one control period's controller work (every task of the phase, both passes of the hierarchical
//   QP, wheel torques) for n robots caging an object, in the formation and the manipulation phase.
// - ControlStepTwoPass: the same with the projection cascade the hierarchical QP replaced (two_pass_baseline.h),
//   for comparison in the same run.
// - ObstacleQueries: the FCL nearest-point queries of one step (every robot against every obstacle).
// - PlantStep: one control period of the plant (10 contact sub-steps).
// - WholeScene: config/paper_scene.textproto from start to done in one process, DTMC, no log.
#include <benchmark/benchmark.h>

#include <cmath>
#include <random>
#include <vector>

#include "caging/io/config.h"
#include "caging/control/controller.h"
#include "caging/mission/mission.h"
#include "caging/decision/phases.h"
#include "caging/plant/physics.h"
#include "two_pass_baseline.h"

namespace caging {
namespace {

Scene PaperScene() { return LoadScene(std::string(CAGING_CONFIG_DIR) + "/paper_scene.textproto"); }

// The paper's scene with n robots on their formation circle around the object, the circle widened where n robots
// would not fit on 2.5 m, and the object sized into the caging band. The grip and manipulation phases' collision
// distances, which the scene file gives in chords, are those of n robots (as config/paper_scene_12_robots.textproto
// has them): with three robots' 4.24 m, every pair of n robots 1 m apart would violate it.
Scene SceneWithRobots(int n) {
  Scene scene = PaperScene();
  const double r = scene.robot.body_radius_m;
  const double three_robots_chord = scene.chord_m();
  scene.formation_radius_m = std::max(2.5, 1.0 / (2 * std::sin(M_PI / n)));  // chord >= 1 m
  scene.object.radius_m = scene.formation_radius_m - r - 0.05;
  scene.manipulation.permissible_radius_m = scene.formation_radius_m;
  scene.robot_start.clear();
  scene.parking.clear();
  for (int i = 0; i < n; ++i) {
    const double angle = 2 * M_PI * i / n;
    const Eigen::Vector2d on_circle = scene.object_start + scene.formation_radius_m * Eigen::Vector2d(std::cos(angle), std::sin(angle));
    scene.robot_start.emplace_back(on_circle.x(), on_circle.y(), 0.0);
    const Eigen::Vector2d parked = scene.object_goal + (scene.formation_radius_m + 2) * Eigen::Vector2d(std::cos(angle), std::sin(angle));
    scene.parking.emplace_back(parked.x(), parked.y(), angle);
  }
  const double per_chord = scene.chord_m() / three_robots_chord;
  for (InequalityParams* collision : {&scene.grip.collision.params, &scene.manipulation.collision.params}) {
    collision->min_distance_m *= per_chord;
    collision->activation_distance_m *= per_chord;
  }
  return scene;
}

ProximityTable MakeTable(int robots, int obstacles) {
  ProximityTable table;
  table.Resize(robots, obstacles);
  return table;
}

// Everything one control step needs, built once.
struct Bench {
  explicit Bench(int n)
      : scene(SceneWithRobots(n)),
        model(scene.robot),
        obstacles(scene.obstacles, scene.obstacle_height_m),
        phases(BuildPhases(scene)),
        proximity(MakeTable(n, obstacles.size())),
        context{&proximity, scene.object_start, scene.object.radius_m},
        controller(model, n, scene.hierarchy, TaskStacksOf(phases), context),
        two_pass(model, n, scene.hierarchy, TaskStacksOf(phases), context),
        physics(model, obstacles, scene.object, scene.contact),
        team(n),
        contact(Eigen::VectorXd::Zero(3 * n)) {
    std::mt19937_64 rng(42);
    std::normal_distribution<double> jitter(0.0, 0.05);
    for (int i = 0; i < n; ++i) {
      team.q.segment<3>(3 * i) = scene.robot_start[i];
      // Robots a little off the circle and moving, so that inequality rows are present and active.
      team.q(3 * i) += jitter(rng);
      team.q(3 * i + 1) += jitter(rng);
      team.qdot(3 * i) = 4 * jitter(rng);
      team.qdot(3 * i + 1) = 4 * jitter(rng);
    }
    object.position = scene.object_start;
    obstacles.QueryAll(team, &proximity);
    out.wrench_body.setZero(3 * n);
    out.wheel_torques.setZero(3 * n);
  }
  Scene scene;
  RobotinoModel model;
  ObstacleField obstacles;
  std::vector<PhaseStack> phases;
  ProximityTable proximity;
  TaskContext context;
  TaskStackController controller;
  baseline::TwoPassController two_pass;
  PhysicsWorld physics;
  TeamState team;
  ObjectState object;
  Eigen::VectorXd contact;
  ControlOutput out;
};

// One control period of n = range(0) robots in phase range(1), by the controller `member` of the bench.
template <typename Controller>
void RunControlStep(benchmark::State& state, Controller Bench::*member) {
  Bench b(static_cast<int>(state.range(0)));
  const PhaseStack& phase = b.phases[state.range(1)];
  Controller& controller = b.*member;
  for (auto _ : state) {
    b.obstacles.QueryAll(b.team, &b.proximity);  // the step's FCL queries, as the environment makes them
    controller.Compute(phase.levels, b.team, b.context, b.contact, true, &b.out);
    benchmark::DoNotOptimize(b.out.wheel_torques.data());
  }
  state.SetLabel(PhaseName(phase.id));
  state.counters["rank"] = b.out.rank;
}

void ControlStep(benchmark::State& state) { RunControlStep(state, &Bench::controller); }
void ControlStepTwoPass(benchmark::State& state) { RunControlStep(state, &Bench::two_pass); }

const std::vector<std::vector<int64_t>> kControlStepArgs = {
    {3, 6, 12, 24, 48}, {static_cast<int>(PhaseId::kFormation), static_cast<int>(PhaseId::kManipulation)}};
BENCHMARK(ControlStep)->ArgsProduct(kControlStepArgs)->Unit(benchmark::kMicrosecond);
BENCHMARK(ControlStepTwoPass)->ArgsProduct(kControlStepArgs)->Unit(benchmark::kMicrosecond);

void ObstacleQueries(benchmark::State& state) {
  Bench b(static_cast<int>(state.range(0)));
  for (auto _ : state) {
    b.obstacles.QueryAll(b.team, &b.proximity);
    benchmark::DoNotOptimize(b.proximity.at(0, 0).distance_m);
  }
  state.counters["queries"] = b.team.robots() * b.obstacles.size();
}
BENCHMARK(ObstacleQueries)->Arg(3)->Arg(6)->Arg(12)->Arg(24)->Arg(48)->Unit(benchmark::kMicrosecond);

void PlantStep(benchmark::State& state) {
  Bench b(static_cast<int>(state.range(0)));
  const TeamState start = b.team;
  const Eigen::VectorXd torques = Eigen::VectorXd::Zero(3 * b.team.robots());
  for (auto _ : state) {
    b.team = start;  // stay where contacts and obstacles are what they were
    b.physics.Step(b.scene.dt_s, torques, &b.team, &b.object, &b.contact);
    benchmark::DoNotOptimize(b.team.q.data());
  }
}
BENCHMARK(PlantStep)->Arg(3)->Arg(6)->Arg(12)->Arg(24)->Arg(48)->Unit(benchmark::kMicrosecond);

void WholeScene(benchmark::State& state) {
  const Scene scene = PaperScene();
  long steps = 0;
  for (auto _ : state) {
    Mission mission(scene, AgentKind::kDtmc, scene.agent.default_seed);
    while (!mission.finished()) mission.Step();
    steps = mission.Summarize(0).steps;
    benchmark::DoNotOptimize(steps);
  }
  state.counters["steps"] = static_cast<double>(steps);
}
BENCHMARK(WholeScene)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace caging

BENCHMARK_MAIN();
