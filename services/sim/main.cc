// caging-sim: the whole caging mission in one process.
//
//   caging-sim --config FILE --out DIR [--agent dtmc|fsm|dtmc-recovering] [--seed N] [--quiet]
//
// Writes DIR/summary.json, DIR/steps.csv and the recording DIR/run.mcap (docs/recording.md). Exit code: 0 the
// mission succeeded, 1 it failed, 2 bad input (flags, config or an output directory that cannot be made; nothing is
// written), 3 the run stopped on an error: a numerical fault (named in summary.json and on the recording's /faults)
// or an output that could not be written.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>

#include "caging/io/command_line.h"
#include "caging/io/config.h"
#include "caging/mission/mission.h"
#include "caging/io/run_output.h"
#include "caging/recording/run_recording.h"

namespace {

const std::vector<caging::Flag> kFlags = {
    {"--config", "FILE", "the scene (config/*.textproto)"},
    {"--out", "DIR", "where steps.csv, run.mcap and summary.json go (made if missing)"},
    {"--agent", "NAME", "the decision agent: " + caging::AgentNames() + " (default dtmc)"},
    {"--seed", "N", "the agent's seed (default: the scene's)"},
    {"--quiet", "", "no progress lines"}};

struct SimOptions {
  caging::Scene scene;
  std::string config_path, out_dir;
  caging::AgentKind agent = caging::AgentKind::kDtmc;
  std::uint64_t seed = 0;
  bool quiet = false;
};

// Throws UsageError or ConfigError.
SimOptions ParseFlags(const caging::CommandLine& flags) {
  SimOptions o;
  o.agent = flags.GetAgent("--agent", caging::AgentKind::kDtmc);
  o.out_dir = flags.Required("--out");
  o.config_path = flags.Required("--config");
  o.scene = caging::LoadScene(o.config_path);
  o.seed = flags.GetUint("--seed", o.scene.agent.default_seed);
  o.quiet = flags.has("--quiet");
  std::error_code error;
  std::filesystem::create_directories(o.out_dir, error);
  if (error) throw caging::UsageError("--out " + o.out_dir + ": cannot create the directory: " + error.message());
  return o;
}


// Runs the mission to its end, writing the log, the recording and the summary. Returns the exit code.
int RunMission(const SimOptions& o) {
  const caging::Scene& scene = o.scene;
  caging::Mission mission(scene, o.agent, o.seed);
  caging::StepLogWriter log(o.out_dir, scene.robots());
  caging::RunRecording recording(o.out_dir, scene, {o.config_path, o.agent, o.seed, "caging-sim"});
  const auto start = std::chrono::steady_clock::now();
  const long progress_every = scene.periods_per_second();  // once per simulated second
  std::string fault;
  try {
    while (!mission.finished()) {
      const caging::StepRecord& record = mission.Step();
      log.Append(record);
      recording.AddStep(record);
      if (mission.phase() != record.phase) {
        recording.AddPhaseTransition(mission.time_s(), record.phase, mission.phase());
      }
      if (!o.quiet && record.step % progress_every == 0) {
        std::fputs(caging::ProgressLine(record, scene.object_goal).c_str(), stderr);
      }
    }
  } catch (const caging::NumericalFault& e) {
    fault = e.what();
    std::cerr << "caging-sim: stopped: " << fault << "\n";
    recording.AddFault(caging::NumericalFaultEvent(e, mission.time_s(), "caging-sim", 1));
  }
  log.Close();
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  caging::MissionSummary summary = mission.Summarize(wall);
  if (!fault.empty()) {
    summary.success = false;
    summary.failures.insert(summary.failures.begin(), "numerical fault: " + fault);
  }
  caging::WriteSummary(o.out_dir, summary);
  recording.Finish(summary);
  if (!o.quiet) {
    std::fprintf(stderr, "%s: %s in %.2f s simulated (%ld steps, %.3f s wall); object %.3f m from goal\n",
                 scene.name.c_str(), summary.success ? "SUCCESS" : "FAILURE", summary.sim_time_s, summary.steps,
                 wall, summary.final_object_error_m);
    for (const std::string& f : summary.failures) std::fprintf(stderr, "  failure: %s\n", f.c_str());
  }
  if (!fault.empty()) return 3;
  return summary.success ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  SimOptions options;
  try {
    const caging::CommandLine flags("caging-sim", "The whole caging mission in one process.", argc, argv, kFlags);
    if (flags.help_asked()) {
      std::cout << flags.help();
      return 0;
    }
    options = ParseFlags(flags);
  } catch (const caging::UsageError& e) {
    std::cerr << "caging-sim: " << e.what() << " (caging-sim --help lists the flags)\n";
    return 2;
  } catch (const caging::ConfigError& e) {
    std::cerr << "caging-sim: " << e.what() << "\n";
    return 2;
  }
  try {
    return RunMission(options);
  } catch (const std::exception& e) {
    std::cerr << "caging-sim: " << e.what() << "\n";
    return 3;
  }
}
