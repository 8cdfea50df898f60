// caging-sim end to end, as a user runs it: every shipped scene with both agents must succeed, and what it writes
// must say so in a way the test can check independently of the simulator's own verdict.
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <vector>

#include "../run_outputs.h"
#include "sim_runner.h"

namespace caging::testing {
namespace {

struct Csv {
  std::map<std::string, int> column;
  std::vector<std::vector<std::string>> rows;
  double Number(size_t row, const std::string& name) const { return std::stod(rows[row][column.at(name)]); }
  const std::string& Cell(size_t row, const std::string& name) const { return rows[row][column.at(name)]; }
};

Csv ParseCsv(const std::string& text) {
  Csv csv;
  std::istringstream in(text);
  std::string line;
  bool header = true;
  while (std::getline(in, line)) {
    std::vector<std::string> cells;
    std::string cell;
    std::istringstream fields(line);
    while (std::getline(fields, cell, ',')) cells.push_back(cell);
    if (!line.empty() && line.back() == ',') cells.emplace_back();
    if (header) {
      for (size_t k = 0; k < cells.size(); ++k) csv.column[cells[k]] = static_cast<int>(k);
      header = false;
    } else {
      csv.rows.push_back(cells);
    }
  }
  return csv;
}

int PhaseIndex(const std::string& name) {
  static const std::map<std::string, int> index{{"formation", 0}, {"grip", 1}, {"manipulation", 2}, {"waiting", 3}};
  return index.at(name);
}

// The caging condition recomputed from the log: no overlap beyond the contact tolerance, no neighbour gap the
// object fits through, the object's centre inside the robots' polygon.
bool CagedInLog(const Csv& log, size_t row, int robots, double R, double r, double overlap_tolerance) {
  const double cx = log.Number(row, "object_x"), cy = log.Number(row, "object_y");
  std::vector<std::pair<double, std::pair<double, double>>> by_angle;
  for (int i = 0; i < robots; ++i) {
    const double x = log.Number(row, "r" + std::to_string(i) + "_x");
    const double y = log.Number(row, "r" + std::to_string(i) + "_y");
    if (std::hypot(x - cx, y - cy) < R + r - overlap_tolerance) return false;
    by_angle.push_back({std::atan2(y - cy, x - cx), {x, y}});
  }
  std::sort(by_angle.begin(), by_angle.end());
  for (int k = 0; k < robots; ++k) {
    const auto& a = by_angle[k];
    const auto& b = by_angle[(k + 1) % robots];
    const double gap = std::hypot(a.second.first - b.second.first, a.second.second - b.second.second);
    if (gap >= 2 * (R + r)) return false;
    const double angular = k + 1 < robots ? b.first - a.first : b.first + 2 * M_PI - a.first;
    if (angular >= M_PI) return false;
  }
  return true;
}

struct Case {
  std::string config;
  std::string agent;
  int robots;
  double object_radius;
};

void PrintTo(const Case& c, std::ostream* os) { *os << c.config << " " << c.agent; }

class MissionTest : public ::testing::TestWithParam<Case> {};

TEST_P(MissionTest, SucceedsAsTheIssueRequires) {
  const Case& c = GetParam();
  const auto out = ScratchPath(c.config + "_" + c.agent);
  const SimRun run = RunSim("--config " + ConfigPath(c.config) + " --out " + out.string() + " --agent " + c.agent, out);
  ASSERT_EQ(run.exit_code, 0) << run.stderr_text;
  ASSERT_FALSE(run.summary.empty());
  EXPECT_EQ(JsonField(run.summary, "success"), "true") << run.summary;
  EXPECT_EQ(JsonField(run.summary, "agent"), "\"" + c.agent + "\"");
  EXPECT_EQ(JsonNumber(run.summary, "robots"), c.robots);
  EXPECT_LE(JsonNumber(run.summary, "sim_time_s"), 120.0);
  EXPECT_LE(JsonNumber(run.summary, "final_object_error_m"), 0.25);
  EXPECT_LE(JsonNumber(run.summary, "final_parking_error_m"), 0.05);
  EXPECT_GE(JsonNumber(run.summary, "min_robot_obstacle_clearance_m"), 0.0);
  EXPECT_GE(JsonNumber(run.summary, "min_robot_robot_clearance_m"), 0.0);
  EXPECT_GE(JsonNumber(run.summary, "min_obstacle_margin_m"), -0.02);  // the scenes' documented tolerance
  EXPECT_EQ(JsonNumber(run.summary, "caged_fraction_in_manipulation"), 1.0);

  // All phases entered, in order, as the log shows too.
  const std::string entries = JsonField(run.summary, "phase_entry_times_s");
  EXPECT_EQ(entries.find("null"), std::string::npos) << entries;
  const Csv log = ParseCsv(run.steps);
  ASSERT_GT(log.rows.size(), 100u);
  EXPECT_EQ(static_cast<double>(log.rows.size()), JsonNumber(run.summary, "steps"));
  int phase = 0;
  int phases_seen = 1;
  size_t manipulation_rows = 0, caged_rows = 0;
  for (size_t k = 0; k < log.rows.size(); ++k) {
    const int p = PhaseIndex(log.Cell(k, "phase"));
    ASSERT_GE(p, phase) << "phase went back at step " << k;
    if (p > phase) ++phases_seen;
    ASSERT_LE(p, phase + 1) << "a phase was skipped at step " << k;
    phase = p;
    if (p == 2) {
      ++manipulation_rows;
      caged_rows += CagedInLog(log, k, c.robots, c.object_radius, 0.2, 0.01) ? 1 : 0;
    }
  }
  EXPECT_EQ(phases_seen, 4);
  EXPECT_GT(manipulation_rows, 0u);
  EXPECT_EQ(caged_rows, manipulation_rows) << "the object was not caged at every manipulation step";
  // The object really moved, and ended near its goal as the log tells it.
  EXPECT_GT(std::hypot(log.Number(log.rows.size() - 1, "object_x") - log.Number(0, "object_x"),
                       log.Number(log.rows.size() - 1, "object_y") - log.Number(0, "object_y")),
            10.0);
  EXPECT_EQ(run.steps.find("nan"), std::string::npos);
  EXPECT_EQ(run.steps.find("inf"), std::string::npos);
}

INSTANTIATE_TEST_SUITE_P(
    Scenes, MissionTest,
    ::testing::Values(Case{"paper_scene.textproto", "dtmc", 3, 2.25}, Case{"paper_scene.textproto", "fsm", 3, 2.25},
                      Case{"paper_scene_4_robots.textproto", "dtmc", 4, 2.25},
                      Case{"paper_scene_4_robots.textproto", "fsm", 4, 2.25},
                      Case{"paper_scene_6_robots.textproto", "dtmc", 6, 2.25},
                      Case{"paper_scene_6_robots.textproto", "fsm", 6, 2.25},
                      Case{"paper_scene_12_robots.textproto", "dtmc", 12, 2.25},
                      Case{"paper_scene_12_robots.textproto", "fsm", 12, 2.25},
                      Case{"shelves_scene.textproto", "dtmc", 3, 2.25}, Case{"shelves_scene.textproto", "fsm", 3, 2.25}),
    [](const auto& info) {
      std::string name = info.param.config.substr(0, info.param.config.find('.')) + "_" + info.param.agent;
      return name;
    });

TEST(Determinism, SameSeedGivesTheSameBytes) {
  const std::string config = ConfigPath("paper_scene.textproto");
  const auto a = ScratchPath("determinism_a"), b = ScratchPath("determinism_b");
  const SimRun first = RunSim("--config " + config + " --out " + a.string() + " --seed 7 --quiet", a);
  const SimRun second = RunSim("--config " + config + " --out " + b.string() + " --seed 7 --quiet", b);
  ASSERT_FALSE(first.steps.empty());
  EXPECT_EQ(first.steps, second.steps);
  EXPECT_EQ(WithoutWallTime(first.summary), WithoutWallTime(second.summary));
  EXPECT_NE(first.summary.find("\"wall_time_s\""), std::string::npos);
}

TEST(Determinism, AnotherSeedGivesAnotherRun) {
  // The DTMC samples its transitions: a different seed changes when phases change.
  const std::string config = ConfigPath("paper_scene.textproto");
  const auto a = ScratchPath("seed_a"), b = ScratchPath("seed_b");
  const SimRun first = RunSim("--config " + config + " --out " + a.string() + " --seed 7 --quiet", a);
  const SimRun second = RunSim("--config " + config + " --out " + b.string() + " --seed 8 --quiet", b);
  EXPECT_NE(first.steps, second.steps);
}

TEST(Progress, ShowsTimePhaseAlphaAndDistanceWhileRunning) {
  const auto out = ScratchPath("progress");
  const SimRun run = RunSim("--config " + ConfigPath("paper_scene.textproto") + " --out " + out.string(), out);
  ASSERT_EQ(run.exit_code, 0);
  EXPECT_TRUE(std::regex_search(run.stderr_text, std::regex("t= *[0-9.]+ s +phase=grip +alpha=[0-9.]+ +object->goal= *[0-9.]+ m")))
      << run.stderr_text.substr(0, 400);
  EXPECT_NE(run.stderr_text.find("SUCCESS"), std::string::npos);
}

}  // namespace
}  // namespace caging::testing
