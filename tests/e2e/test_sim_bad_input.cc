// Bad input to caging-sim is refused before anything runs: exit code 2, a message naming the file, the line and
// what is wrong, and nothing written. A NaN arising inside a run stops it with exit code 3 and a diagnostic,
// and never reaches the log.
#include <gtest/gtest.h>

#include "sim_runner.h"

namespace caging::testing {
namespace {

struct BadConfig {
  std::string name;
  std::string find;
  std::string replace;
  std::string expected;  // in the message
  std::string line_of = "";  // the text on the line the message must name; default: the replacement
};

void PrintTo(const BadConfig& c, std::ostream* os) { *os << c.name; }

// 1-based line of the first occurrence of `needle` in `text`.
int LineOf(const std::string& text, const std::string& needle) {
  const size_t at = text.find(needle);
  return at == std::string::npos ? -1 : 1 + static_cast<int>(std::count(text.begin(), text.begin() + at, '\n'));
}

class BadConfigTest : public ::testing::TestWithParam<BadConfig> {};

TEST_P(BadConfigTest, IsRefusedWithFileLineAndReason) {
  const BadConfig& c = GetParam();
  const std::string original = ReadFile(ConfigPath("paper_scene.textproto"));
  const size_t at = original.find(c.find);
  ASSERT_NE(at, std::string::npos) << "the test's anchor text is gone from paper_scene.textproto: " << c.find;
  const std::string text = original.substr(0, at) + c.replace + original.substr(at + c.find.size());
  const auto dir = ScratchPath("bad_" + c.name);
  std::filesystem::create_directories(dir);
  const std::string path = (dir / "scene.textproto").string();
  std::ofstream(path) << text;
  const auto out = dir / "out";

  const SimRun run = RunSim("--config " + path + " --out " + out.string(), out);
  EXPECT_EQ(run.exit_code, 2) << run.stderr_text;
  const std::string where = path + ":" + std::to_string(LineOf(text, c.line_of.empty() ? c.replace : c.line_of)) + ":";
  EXPECT_NE(run.stderr_text.find(where), std::string::npos) << "expected '" << where << "' in: " << run.stderr_text;
  EXPECT_NE(run.stderr_text.find(c.expected), std::string::npos) << run.stderr_text;
  EXPECT_FALSE(std::filesystem::exists(out)) << "nothing may be written for a refused config";
}

INSTANTIATE_TEST_SUITE_P(
    Cases, BadConfigTest,
    ::testing::Values(
        BadConfig{"unknown_field", "  dt_s: 0.01", "  time_step_s: 0.01", "time_step_s"},
        BadConfig{"syntax_error", "  max_sim_time_s: 120", "  max_sim_time_s 120 }", "Expected \":\""},
        BadConfig{"negative_radius", "center { x: 20 y: 0 } radius_m: 3", "center { x: 20 y: 0 } radius_m: -3",
                  "must be positive"},
        BadConfig{"zero_dt", "  dt_s: 0.01", "  dt_s: 0", "dt_s: must be positive"},
        BadConfig{"negative_dt", "  dt_s: 0.01", "  dt_s: -0.01", "dt_s: must be positive"},
        BadConfig{"not_a_number", "  mass_kg: 2.0", "  mass_kg: nan", "must be a finite number"},
        BadConfig{"robot_in_obstacle", "robot_start { x: 1.0 y: 16.5", "robot_start { x: 5.0 y: 15.5",
                  "starts inside obstacle 'C1'"},
        BadConfig{"robots_overlap", "robot_start { x: 1.5 y: 8.0", "robot_start { x: 1.2 y: 16.4",
                  "robot 1 starts overlapping robot 0"},
        BadConfig{"object_too_small", "  radius_m: 2.25", "  radius_m: 1.5", "cannot be caged"},
        BadConfig{"object_too_large", "  radius_m: 2.25", "  radius_m: 2.4", "cannot be caged"},
        BadConfig{"two_robots",
                  "robot_start { x: 3.0 y: 1.5 theta_rad: 0.0 }\n",
                  "", "at least 3 robots", "robot_start {"},
        BadConfig{"negative_gain", "circle { kp: 2 kd: 3", "circle { kp: -2 kd: 3", "kp: must be positive"}),
    [](const auto& info) { return info.param.name; });

TEST(BadFlags, AreRefusedWithUsage) {
  const std::string config = ConfigPath("paper_scene.textproto");
  const auto out = ScratchPath("bad_flags");
  struct FlagCase {
    std::string args, expected;
  };
  for (const FlagCase& c : {FlagCase{"--out " + out.string(), "--config is required"},
                            FlagCase{"--config " + config, "--out is required"},
                            FlagCase{"--config " + config + " --out " + out.string() + " --agent markov",
                                     "--agent must be one of dtmc, fsm, dtmc-recovering"},
                            FlagCase{"--config " + config + " --out " + out.string() + " --seed -3",
                                     "--seed must be a non-negative integer"},
                            FlagCase{"--config " + config + " --out " + out.string() + " --speed 2",
                                     "unknown argument '--speed'"},
                            FlagCase{"--config /nonexistent/scene.textproto --out " + out.string(),
                                     "/nonexistent/scene.textproto: cannot be opened"}}) {
    const SimRun run = RunSim(c.args, out);
    EXPECT_EQ(run.exit_code, 2) << c.args;
    EXPECT_NE(run.stderr_text.find(c.expected), std::string::npos) << c.args << "\n" << run.stderr_text;
    EXPECT_FALSE(std::filesystem::exists(out)) << c.args;
  }
}

TEST(NumericalFault, StopsTheRunAndNamesStepAndQuantity) {
  // Valid by every range check, but a robot this light makes the integrator overflow within a few steps.
  std::string text = ReadFile(ConfigPath("paper_scene.textproto"));
  for (const auto& [find, replace] :
       {std::pair<std::string, std::string>{"  mass_kg: 1.0 ", "  mass_kg: 1e-300 "},
        {"  body_inertia_kgm2: 0.0083", "  body_inertia_kgm2: 1e-300"},
        {"  wheel_inertia_kgm2: 0.01", "  wheel_inertia_kgm2: 0"}}) {
    const size_t at = text.find(find);
    ASSERT_NE(at, std::string::npos) << find;
    text.replace(at, find.size(), replace);
  }
  const auto dir = ScratchPath("numerical_fault");
  std::filesystem::create_directories(dir);
  const std::string path = (dir / "scene.textproto").string();
  std::ofstream(path) << text;
  const auto out = dir / "out";
  const SimRun run = RunSim("--config " + path + " --out " + out.string() + " --quiet", out);
  EXPECT_EQ(run.exit_code, 3) << run.stderr_text;
  EXPECT_TRUE(std::regex_search(run.stderr_text, std::regex("non-finite [a-z ]+ at step [0-9]+"))) << run.stderr_text;
  EXPECT_EQ(JsonField(run.summary, "success"), "false");
  EXPECT_NE(JsonField(run.summary, "failures").find("numerical fault"), std::string::npos) << run.summary;
  ASSERT_FALSE(run.steps.empty());
  EXPECT_EQ(run.steps.find("nan"), std::string::npos);
  EXPECT_EQ(run.steps.find("inf"), std::string::npos);
}

}  // namespace
}  // namespace caging::testing
