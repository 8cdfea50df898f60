// caging-experiment run as a user runs it, on a handful of seeds: the output's shape and consistency (rates in
// [0, 1] inside their intervals, one cell per agent and failure model, series as long as the time grid), the same
// bytes for the same seeds whatever the thread count, and bad flags refused with exit code 2.
#include <gtest/gtest.h>

#include <regex>

#include "sim_runner.h"

namespace caging::testing {
namespace {

constexpr const char* kModels =
    "none;drop:robot-0@14+10=0.5;spurious:robots@14+10=0.1,sigma_xy=0.05,sigma_theta=0.05";

struct ExperimentRun {
  int exit_code = -1;
  std::string stderr_text, json, md;
};

ExperimentRun RunExperiment(const std::string& args, const std::filesystem::path& out) {
  const std::filesystem::path err = out.string() + ".stderr";
  std::filesystem::create_directories(err.parent_path());
  const std::string command =
      std::string(CAGING_EXPERIMENT_BINARY) + " " + args + " 2> '" + err.string() + "' < /dev/null";
  const int status = std::system(command.c_str());
  ExperimentRun run;
  run.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  run.stderr_text = ReadFile(err);
  if (std::filesystem::exists(out / "experiment.json")) run.json = ReadFile(out / "experiment.json");
  if (std::filesystem::exists(out / "experiment.md")) run.md = ReadFile(out / "experiment.md");
  return run;
}

std::string Args(const std::filesystem::path& out, int threads) {
  return "--config " + ConfigPath("paper_scene.textproto") + " --out " + out.string() + " --seeds 4 --grid-dt 1" +
         " --threads " + std::to_string(threads) + " --quiet --faults '" + kModels + "'";
}

size_t Count(const std::string& text, const std::string& needle) {
  size_t n = 0;
  for (size_t at = text.find(needle); at != std::string::npos; at = text.find(needle, at + 1)) ++n;
  return n;
}

// The number of entries of the JSON array that follows `"key": ` at `from`.
size_t ArrayLength(const std::string& json, const std::string& key, size_t from = 0) {
  const size_t at = json.find("\"" + key + "\": [", from);
  if (at == std::string::npos) return 0;
  const size_t open = json.find('[', at), close = json.find(']', open);
  const std::string body = json.substr(open + 1, close - open - 1);
  return body.empty() ? 0 : Count(body, ",") + 1;
}

TEST(Experiment, OutputHasItsShapeAndIsConsistent) {
  const auto out = ScratchPath("experiment_a");
  const ExperimentRun run = RunExperiment(Args(out, 2), out);
  ASSERT_EQ(run.exit_code, 0) << run.stderr_text;
  // One cell per agent and failure model.
  EXPECT_EQ(Count(run.json, "\"agent\": "), 9u);
  EXPECT_EQ(Count(run.md, "\n| "), 9u);  // the rows (the header opens the file; then "|---")
  for (const char* agent : {"\"dtmc\"", "\"fsm\"", "\"dtmc-recovering\""}) {
    EXPECT_EQ(Count(run.json, "\"agent\": " + std::string(agent)), 3u) << agent;
  }
  // Every rate lies in [0, 1] and inside its interval, which lies in [0, 1].
  const std::regex rate(R"re("count": (\d+), "rate": ([0-9.e-]+), "ci95": \[([0-9.e-]+), ([0-9.e-]+)\])re");
  int rates = 0;
  for (auto it = std::sregex_iterator(run.json.begin(), run.json.end(), rate); it != std::sregex_iterator(); ++it) {
    const long count = std::stol((*it)[1]);
    const double r = std::stod((*it)[2]), low = std::stod((*it)[3]), high = std::stod((*it)[4]);
    EXPECT_NEAR(r, count / 4.0, 1e-12);
    EXPECT_LE(0.0, low);
    EXPECT_LE(low, r);
    EXPECT_LE(r, high);
    EXPECT_LE(high, 1.0);
    ++rates;
  }
  EXPECT_EQ(rates, 9 * 3);  // success, premature, premature and failed
  // The time grid covers the scene's 120 s at 1 s; every series has one value per grid time.
  const size_t grid = ArrayLength(run.json, "time_grid_s");
  EXPECT_EQ(grid, 120u);
  size_t from = run.json.find("\"cells\"");
  for (int cell = 0; cell < 9; ++cell) {
    from = run.json.find("\"phase_mean\"", from);
    ASSERT_NE(from, std::string::npos);
    for (const char* key : {"phase_mean", "phase_variance", "phase_variance_ci95_low", "phase_variance_ci95_high"}) {
      EXPECT_EQ(ArrayLength(run.json, key, from), grid) << key << " of cell " << cell;
    }
    ++from;
  }
  // Phase means lie in [0, 4] and every run starts in the formation phase: mean and variance 0 at t = 0.
  EXPECT_NE(run.json.find("\"phase_mean\": [0, "), std::string::npos);
  EXPECT_EQ(run.json.find("nan"), std::string::npos);
}

TEST(Experiment, SameSeedsSameBytesWhateverTheThreads) {
  const auto a = ScratchPath("experiment_b1"), b = ScratchPath("experiment_b2");
  const ExperimentRun one = RunExperiment(Args(a, 1), a);
  const ExperimentRun two = RunExperiment(Args(b, 2), b);
  ASSERT_EQ(one.exit_code, 0) << one.stderr_text;
  ASSERT_EQ(two.exit_code, 0) << two.stderr_text;
  EXPECT_EQ(one.json, two.json);
  EXPECT_EQ(one.md, two.md);
}

TEST(Experiment, BadFlagsAreRefusedWithExitCodeTwo) {
  const std::string config = " --config " + ConfigPath("paper_scene.textproto");
  struct Case {
    std::string args, expected;
  };
  for (const Case& c : {Case{"--seeds 0" + config, "--seeds"}, Case{"--seeds x" + config, "--seeds"},
                        Case{"--agents dtmc,mdp" + config, "'mdp'"}, Case{"--agents fsm,fsm" + config, "twice"},
                        Case{"--faults 'drop:robot-0@1+1'" + config, "=PROBABILITY"},
                        Case{"--faults 'stale:robot-7@1+1'" + config, "robot must be"},
                        Case{"--faults 'jam:robot-0@1+1'" + config, "unknown kind 'jam'"},
                        Case{"--faults 'kill:robot-0@1'" + config, "not a measurement fault"},
                        Case{"--faults 'stale:robot-0+1'" + config, "needs the window's start @T"},
                        Case{"--grid-dt -1" + config, "--grid-dt"}, Case{"--threads 0" + config, "--threads"},
                        Case{"--bogus 1" + config, "--bogus"}, Case{"--config /nonexistent.textproto", "nonexistent"},
                        Case{"", "--config"}}) {
    const auto out = ScratchPath("experiment_bad");
    const ExperimentRun run = RunExperiment(c.args + " --out " + out.string(), out);
    EXPECT_EQ(run.exit_code, 2) << c.args << ": " << run.stderr_text;
    EXPECT_NE(run.stderr_text.find(c.expected), std::string::npos) << c.args << ": " << run.stderr_text;
    EXPECT_TRUE(run.json.empty()) << c.args;
  }
}

}  // namespace
}  // namespace caging::testing
