// caging-sim: the whole caging mission in one process.
//
//   caging-sim --config FILE --out DIR [--agent dtmc|fsm] [--seed N] [--quiet]
//
// Writes DIR/summary.json and DIR/steps.csv. Exit code: 0 the mission succeeded, 1 it failed, 2 bad input
// (flags, config or an output directory that cannot be made; nothing is written), 3 the run stopped on an error:
// a numerical fault (named in summary.json) or an output that could not be written.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>

#include "caging/command_line.h"
#include "caging/config.h"
#include "caging/mission.h"
#include "caging/run_output.h"

namespace {

constexpr const char* kUsage =
    "usage: caging-sim --config FILE --out DIR [--agent dtmc|fsm] [--seed N] [--quiet]\n";


}  // namespace

int main(int argc, char** argv) {
  caging::Scene scene;
  caging::AgentKind agent = caging::AgentKind::kDtmc;
  std::uint64_t seed = 0;
  std::string out_dir;
  bool quiet = false;
  try {
    const caging::CommandLine flags(argc, argv, {"--config", "--out", "--agent", "--seed"}, {"--quiet", "--help"});
    if (flags.has("--help")) {
      std::cout << kUsage;
      return 0;
    }
    const std::string agent_name = flags.Get("--agent", "dtmc");
    if (agent_name != "dtmc" && agent_name != "fsm") {
      throw caging::UsageError("--agent must be 'dtmc' or 'fsm', got '" + agent_name + "'");
    }
    agent = agent_name == "dtmc" ? caging::AgentKind::kDtmc : caging::AgentKind::kFsm;
    out_dir = flags.Required("--out");
    scene = caging::LoadScene(flags.Required("--config"));
    seed = flags.GetUint("--seed", scene.agent.default_seed);
    quiet = flags.has("--quiet");
    std::error_code error;
    std::filesystem::create_directories(out_dir, error);
    if (error) throw caging::UsageError("--out " + out_dir + ": cannot create the directory: " + error.message());
  } catch (const caging::UsageError& e) {
    std::cerr << "caging-sim: " << e.what() << "\n" << kUsage;
    return 2;
  } catch (const caging::ConfigError& e) {
    std::cerr << "caging-sim: " << e.what() << "\n";
    return 2;
  }

  try {
    caging::Mission mission(scene, agent, seed);
    caging::StepLogWriter log(out_dir, scene.robots());
    const auto start = std::chrono::steady_clock::now();
    const long progress_every = std::max(1L, std::lround(1.0 / scene.dt_s));  // once per simulated second
    std::string fault;
    try {
      while (!mission.finished()) {
        const caging::StepRecord& record = mission.Step();
        log.Append(record);
        if (!quiet && record.step % progress_every == 0) {
          std::fputs(caging::ProgressLine(record, scene.object_goal).c_str(), stderr);
        }
      }
    } catch (const caging::NumericalFault& e) {
      fault = e.what();
      std::cerr << "caging-sim: stopped: " << fault << "\n";
    }
    log.Close();
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    caging::MissionSummary summary = mission.Summarize(wall);
    if (!fault.empty()) {
      summary.success = false;
      summary.failures.insert(summary.failures.begin(), "numerical fault: " + fault);
    }
    caging::WriteSummary(out_dir, summary);
    if (!quiet) {
      std::fprintf(stderr, "%s: %s in %.2f s simulated (%ld steps, %.3f s wall); object %.3f m from goal\n",
                   scene.name.c_str(), summary.success ? "SUCCESS" : "FAILURE", summary.sim_time_s, summary.steps,
                   wall, summary.final_object_error_m);
      for (const std::string& f : summary.failures) std::fprintf(stderr, "  failure: %s\n", f.c_str());
    }
    if (!fault.empty()) return 3;
    return summary.success ? 0 : 1;
  } catch (const std::exception& e) {
    std::cerr << "caging-sim: " << e.what() << "\n";
    return 3;
  }
}
