// Strict priority measured on the product: every period of every shipped scene, run by caging-sim with both
// agents, is recomputed from the recording (run.mcap: the states, the object, the phase, at full precision). For
// each inequality level, what the hierarchy truncated at that level gives each row is its level's optimum; no row
// may end the whole solve further below min(bound, that optimum) than round-off. The recomputation is checked
// first: it gives the recorded wrenches.
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <filesystem>
#include <string>
#include <vector>

#include "../bench/two_pass_baseline.h"
#include "caging/io/config.h"
#include "caging/control/controller.h"
#include "caging/model/obstacles.h"
#include "caging/decision/phases.h"
#include "caging/plant/physics.h"
#include "caging/recording/run_playback.h"
#include "sim_runner.h"

namespace caging::testing {
namespace {

constexpr double kAllowedShortfall = 1e-6;  // m/s^2 (rad/s^2): round-off, far below any bound's meaning

// One recorded period rebuilt as the controller saw it.
struct Period {
  TeamState team;
  ObjectState object;
  PhaseId phase;
};

Period Rebuild(const RecordedPeriod& p, int robots) {
  Period out{TeamState(robots), ObjectState{}, static_cast<PhaseId>(p.phase.phase())};
  for (int i = 0; i < robots; ++i) {
    const recording::RobotState& r = p.robots.robots(i);
    out.team.q.segment<3>(3 * i) << r.pose().x(), r.pose().y(), r.pose().theta_rad();
    const Eigen::Vector3d eta(r.body_twist().u_m_s(), r.body_twist().v_m_s(), r.body_twist().omega_rad_s());
    out.team.qdot.segment<3>(3 * i) = Rotation(r.pose().theta_rad()) * eta;
  }
  out.object.position << p.object.position().x(), p.object.position().y();
  out.object.velocity << p.object.velocity().x(), p.object.velocity().y();
  return out;
}

// The rows of a level of the last Compute, as the hierarchy was given them.
struct LevelRows {
  Task::Kind kind;
  bool identity;
  Eigen::MatrixXd J;
  Eigen::VectorXd drift, asked;
};

// What the shipped controller's last solve leaves each inequality row below min(bound, its level's optimum),
// the largest over the rows; the optimum recomputed by a hierarchy of the same rows truncated at that level.
template <typename Controller>
double WorstShortfall(const Controller& controller, const PhaseStack& stack, const Eigen::VectorXd& inertia,
                      const Eigen::MatrixXd& limit_J, const Eigen::VectorXd& limit_bound,
                      const Eigen::VectorXd& final_qddot, const HierarchyParams& params, int* rows_short) {
  std::vector<LevelRows> levels;
  levels.push_back(LevelRows{Task::Kind::kInequality, false, limit_J, Eigen::VectorXd::Zero(limit_J.rows()),
                             limit_bound});
  int widest = static_cast<int>(limit_J.rows()), inequality_rows = widest;
  for (int l = 0; l < controller.levels(); ++l) {
    const TaskRows& rows = controller.rows(l);
    const int m = rows.count;
    levels.push_back(LevelRows{stack.levels[l]->kind(), stack.levels[l]->identity_jacobian(), rows.J.topRows(m),
                               controller.drift(l).head(m), controller.asked(l).head(m)});
    if (!levels.back().identity) widest = std::max(widest, m);
    if (levels.back().kind == Task::Kind::kInequality) inequality_rows += m;
  }
  double worst = 0;
  for (size_t k = 0; k < levels.size(); ++k) {
    if (levels[k].kind != Task::Kind::kInequality) continue;
    HierarchicalQp truncated(static_cast<int>(inertia.size()), widest, inequality_rows, params);
    truncated.Start(inertia);
    for (size_t l = 0; l <= k; ++l) {
      const LevelRows& r = levels[l];
      if (r.kind == Task::Kind::kInequality) {
        truncated.AddInequalityLevel(r.J, r.drift, r.asked);
      } else if (r.identity) {
        truncated.AddIdentityLevel(r.asked, r.drift);
      } else {
        truncated.AddEqualityLevel(r.J, r.drift, r.asked);
      }
    }
    const LevelRows& r = levels[k];
    for (int j = 0; j < r.J.rows(); ++j) {
      const double floor = std::min(r.asked(j), truncated.Predict(r.J.row(j), r.drift(j)));
      const double final_value = r.J.row(j).dot(final_qddot) + r.drift(j);
      const double shortfall = floor - final_value;
      if (shortfall > kAllowedShortfall) ++*rows_short;
      worst = std::max(worst, shortfall);
    }
  }
  return worst;
}

struct Verdict {
  long periods = 0;
  int rows_short = 0;           // the product's controller
  int baseline_rows_short = 0;  // the two-pass cascade it replaced, on the same states
  double worst = 0;
  double worst_wrench_mismatch = 0;
  long periods_mismatched = 0;  // whose recomputed wrench differs from the recorded one by more than 1e-9
};

Verdict CheckRecording(const std::filesystem::path& mcap) {
  const RecordedRun run = ReadRunRecording(mcap.string());
  const Scene scene = ParseScene(run.config.config_text(), mcap.string());
  const int n = scene.robots();
  const RobotinoModel model(scene.robot);
  std::vector<PhaseStack> phases = BuildPhases(scene);
  const ObstacleField obstacles(scene.obstacles, scene.obstacle_height_m);
  const PhysicsWorld physics(model, obstacles, scene.object, scene.contact);
  ProximityTable proximity;
  proximity.Resize(n, obstacles.size());
  TaskContext context{&proximity, scene.object_start, scene.object.radius_m};
  TaskStackController controller(model, n, scene.hierarchy, TaskStacksOf(phases), context);
  baseline::TwoPassController two_pass(model, n, scene.hierarchy, TaskStacksOf(phases), context);
  Eigen::VectorXd contact = Eigen::VectorXd::Zero(3 * n);
  Eigen::Vector2d push;
  ControlOutput out, baseline_out;
  Verdict v;
  bool parked = false;
  for (const RecordedPeriod& recorded : run.periods) {
    const Period p = Rebuild(recorded, n);
    if (p.phase == PhaseId::kDone) continue;
    PhaseStack& stack = phases[static_cast<int>(p.phase)];
    if (p.phase == PhaseId::kWaiting && !parked) {
      // The slots are assigned from the state the waiting phase is entered with: this period's.
      std::vector<Eigen::Vector2d> positions;
      for (int i = 0; i < n; ++i) positions.push_back(p.team.position(i));
      const std::vector<int> slot = AssignParking(positions, p.object.position, scene.parking, scene.object_goal);
      Eigen::VectorXd targets(3 * n);
      for (int i = 0; i < n; ++i) targets.segment<3>(3 * i) = scene.parking[slot[i]];
      WaitingRegulation(stack)->set_targets(targets);
      parked = true;
    }
    obstacles.QueryAll(p.team, &proximity);
    physics.ComputeContacts(p.team, p.object, &contact, &push);
    context.object_position = p.object.position;
    controller.Compute(stack.levels, p.team, context, contact, scene.compensate_contact_forces, &out);
    double mismatch = 0;
    for (int i = 0; i < n; ++i) {
      const recording::BodyWrench& w = recorded.robots.robots(i).wrench_requested();
      const Eigen::Vector3d recorded_wrench(w.fx_n(), w.fy_n(), w.mz_nm());
      mismatch = std::max(mismatch,
                          (out.wrench_body.segment<3>(3 * i) - recorded_wrench).norm() / (1 + recorded_wrench.norm()));
    }
    v.worst_wrench_mismatch = std::max(v.worst_wrench_mismatch, mismatch);
    if (mismatch > 1e-9) ++v.periods_mismatched;
    const Eigen::VectorXd qddot = controller.wrench_world().cwiseQuotient(controller.inertia());
    v.worst = std::max(v.worst, WorstShortfall(controller, stack, controller.inertia(), controller.limit_rows(),
                                               controller.limit_bound(), qddot, scene.hierarchy, &v.rows_short));
    // The cascade it replaced, on the same state: its wrench as it asked it (it scales into the limit after).
    two_pass.Compute(stack.levels, p.team, context, contact, scene.compensate_contact_forces, &baseline_out);
    Eigen::VectorXd baseline_qddot(3 * n);
    for (int i = 0; i < n; ++i) {
      baseline_qddot.segment<3>(3 * i) =
          (Rotation(p.team.heading(i)) * baseline_out.wrench_body.segment<3>(3 * i)).cwiseQuotient(model.inertia());
    }
    int baseline_short = 0;
    WorstShortfall(two_pass, stack, controller.inertia(), Eigen::MatrixXd(0, 3 * n), Eigen::VectorXd(0),
                   baseline_qddot, scene.hierarchy, &baseline_short);
    v.baseline_rows_short += baseline_short;
    ++v.periods;
  }
  return v;
}

class PriorityOnRecordings : public ::testing::TestWithParam<std::string> {};

TEST_P(PriorityOnRecordings, NoInequalityRowEndsBelowItsLevelsOptimum) {
  const std::string scene = GetParam();
  for (const std::string agent : {"dtmc", "fsm"}) {
    const std::filesystem::path out = ScratchPath("priority_" + scene + "_" + agent);
    const SimRun run = RunSim("--config " + ConfigPath(scene + ".textproto") + " --agent " +
                                  agent + " --out " + out.string(),
                              out);
    ASSERT_EQ(run.exit_code, 0) << run.stderr_text;
    const Verdict v = CheckRecording(out / "run.mcap");
    EXPECT_GT(v.periods, 5000) << agent;
    // The recording keeps the body twist, so the velocities are recomputed to round-off, and a period where an
    // active set is decided by a near tie may choose the other side of it: a few periods, not the run.
    EXPECT_LT(v.periods_mismatched, v.periods / 500)
        << agent << ": the recomputation is not the run's (worst relative difference " << v.worst_wrench_mismatch
        << ")";
    EXPECT_EQ(v.rows_short, 0) << agent << ": worst " << v.worst << " m/s^2 over " << v.periods << " periods";
    if (scene == "paper_scene") {
      // The same measure finds the two-pass cascade's failure on these states: the test can fail.
      EXPECT_GT(v.baseline_rows_short, 0) << agent;
    }
    std::cout << scene << " " << agent << ": " << v.periods << " periods (" << v.periods_mismatched
              << " recomputed otherwise, by at most " << v.worst_wrench_mismatch << "), worst shortfall " << v.worst
              << " m/s^2; the two-pass cascade on the same states: " << v.baseline_rows_short
              << " row-periods short by more than " << kAllowedShortfall << "\n";
  }
}

INSTANTIATE_TEST_SUITE_P(ShippedScenes, PriorityOnRecordings,
                         ::testing::Values("paper_scene", "paper_scene_4_robots", "paper_scene_6_robots",
                                           "paper_scene_12_robots", "shelves_scene"));

}  // namespace
}  // namespace caging::testing
