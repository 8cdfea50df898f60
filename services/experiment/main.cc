// caging-experiment: the decision agents under measurement faults, over seeds, in one process.
//
//   caging-experiment --config FILE --out DIR [--seeds N] [--agents LIST] [--faults LIST] [--grid-dt S]
//                     [--threads K] [--quiet]
//
// Runs every agent (LIST: comma-separated dtmc, fsm, dtmc-recovering) with every failure model (LIST: models
// separated by ';', each "none" or fault specs joined by '+', see measurement_faults.h) on seeds 1..N. Seed s runs
// the agent with seed s (so dtmc without faults is caging-sim --seed s) and the measurement channel with
// SplitMix64(s): every agent meets the same fault realisation on the same seed. Writes DIR/experiment.json and
// DIR/experiment.md (docs/experiment.md describes both); they depend only on the flags and the config, never on
// the thread count or the scheduling. Exit code: 0 done, 2 bad input, 3 a run stopped on an unexpected error.
#include <algorithm>
#include <atomic>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <mutex>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "caging/io/command_line.h"
#include "caging/io/config.h"
#include "caging/mission/measurement_faults.h"
#include "caging/mission/mission.h"
#include "caging/mission/statistics.h"

namespace {

using caging::AgentKind;
using caging::Interval;
using caging::MeasurementFault;

const std::vector<caging::Flag> kFlags = {
    {"--config", "FILE", "the scene (config/*.textproto)"},
    {"--out", "DIR", "where experiment.json and experiment.md go (made if missing)"},
    {"--seeds", "N", "runs per agent and failure model, seeds 1..N (default 200)"},
    {"--agents", "LIST", "comma-separated agents: " + caging::AgentNames() + " (default: all three)"},
    {"--faults", "LIST",
     "';'-separated failure models, each 'none' or fault specs joined by '+': drop:TARGET@T+D=P, "
     "stale:TARGET@T+D, spurious:TARGET@T+D=P,sigma_xy=M,sigma_theta=RAD; TARGET robot-K or robots, the window "
     "T <= t < T + D in s (default: the documented set, docs/experiment.md)"},
    {"--grid-dt", "S", "the time grid the phases are sampled on (default 0.5 s)"},
    {"--threads", "K", "runs at once (default 2)"},
    {"--quiet", "", "no progress on stderr"}};

// The documented set (docs/experiment.md): the paper's window 5..10 s, and a window over the end of the formation
// phase and the grip phase, where the phase errors are small and a wrong measurement can decide a transition.
constexpr const char* kDefaultFaults =
    "none;"
    "drop:robot-0@5+5=0.5;"
    "stale:robot-0@5+5;"
    "drop:robot-0@14+10=0.5;"
    "stale:robot-0@14+2;"
    "spurious:robots@14+10=0.1,sigma_xy=0.05,sigma_theta=0.05";

struct FailureModel {
  std::string name;  // as given
  std::vector<MeasurementFault> faults;
};

std::vector<std::string> Split(const std::string& text, char separator) {
  std::vector<std::string> parts;
  size_t start = 0;
  while (true) {
    const size_t at = text.find(separator, start);
    parts.push_back(text.substr(start, at == std::string::npos ? std::string::npos : at - start));
    if (at == std::string::npos) return parts;
    start = at + 1;
  }
}

// A failure model's fault specs: joined by '+', which a spec's +DURATION also uses; a '+' that begins a spec is
// followed by a kind's letter, a duration by a digit.
std::vector<std::string> SplitSpecs(const std::string& model) {
  std::vector<std::string> specs(1);
  for (size_t k = 0; k < model.size(); ++k) {
    if (model[k] == '+' && k + 1 < model.size() && std::isalpha(static_cast<unsigned char>(model[k + 1]))) {
      specs.emplace_back();
    } else {
      specs.back() += model[k];
    }
  }
  return specs;
}

std::uint64_t SplitMix64(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

// What one run leaves for the statistics.
struct RunResult {
  bool success = false;
  std::vector<std::string> failures;
  double completion_time_s = 0;      // entry into done (successful runs)
  int premature_transitions = 0;     // forward transitions with the true error above the FSM's flag
  int back_transitions = 0;
  std::vector<signed char> phase;    // phase index at each grid time
};

RunResult RunOne(const caging::Scene& scene, AgentKind agent, const FailureModel& model, std::uint64_t seed,
                 double premature_norm, const std::vector<long>& grid_steps) {
  caging::MeasurementChannel channel;
  if (!model.faults.empty()) channel = caging::MeasurementChannel(scene.robots(), model.faults, SplitMix64(seed));
  caging::Mission mission(scene, agent, seed, std::move(channel));
  RunResult r;
  r.phase.reserve(grid_steps.size());
  size_t next = 0;
  std::string fault;
  try {
    while (!mission.finished()) {
      const caging::StepRecord& record = mission.Step();
      while (next < grid_steps.size() && grid_steps[next] == record.step) {
        r.phase.push_back(static_cast<signed char>(record.phase));
        ++next;
      }
    }
  } catch (const caging::NumericalFault& e) {
    fault = e.what();
  }
  // After the run ends its last phase holds (done for a finished mission).
  while (r.phase.size() < grid_steps.size()) r.phase.push_back(static_cast<signed char>(mission.phase()));
  caging::MissionSummary summary = mission.Summarize(0.0);
  r.success = summary.success && fault.empty();
  // Causes without their times ("mission not finished (in phase grip) at t=120 s"), so that they can be counted.
  for (const std::string& f : summary.failures) r.failures.push_back(f.substr(0, f.find(" at t=")));
  if (!fault.empty()) r.failures.insert(r.failures.begin(), "numerical fault");
  const auto& done_at = summary.phase_entry_times_s[caging::kPhaseCount];
  if (r.success && done_at) r.completion_time_s = *done_at;
  for (const caging::PhaseTransition& t : mission.transitions()) {
    if (static_cast<int>(t.to) > static_cast<int>(t.from) && t.true_error_norm > premature_norm) {
      ++r.premature_transitions;
    }
  }
  r.back_transitions = mission.control().back_transitions();
  return r;
}

std::string Num(double v) {
  if (!std::isfinite(v)) throw std::runtime_error("a non-finite number reached the experiment's output");
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.10g", v);
  return buffer;
}

std::string Quoted(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') out += '\\';
    out += c;
  }
  return out + "\"";
}

std::string Rate(long count, long n) {
  const Interval ci = caging::WilsonInterval95(count, n);
  return "{\"count\": " + std::to_string(count) + ", \"rate\": " + Num(static_cast<double>(count) / n) +
         ", \"ci95\": [" + Num(ci.low) + ", " + Num(ci.high) + "]}";
}

std::string Array(const std::vector<double>& values) {
  std::string s = "[";
  for (size_t i = 0; i < values.size(); ++i) s += (i ? ", " : "") + Num(values[i]);
  return s + "]";
}

std::string Percent(long count, long n) {
  const Interval ci = caging::WilsonInterval95(count, n);
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "%.1f %% [%.1f, %.1f]", 100.0 * count / n, 100 * ci.low, 100 * ci.high);
  return buffer;
}

void WriteAtomically(const std::string& path, const std::string& text) {
  const std::string partial = path + ".partial";
  {
    std::ofstream out(partial, std::ios::binary);
    out << text;
    out.close();
    if (!out) throw std::runtime_error("cannot write " + partial);
  }
  std::filesystem::rename(partial, path);
}

// What the command line asks for, checked (a UsageError or a ConfigError says what is wrong), and DIR made.
struct ExperimentOptions {
  caging::Scene scene;
  std::string out_dir;
  std::vector<AgentKind> agents;
  std::vector<FailureModel> models;
  long seeds = 200, threads = 2;
  double grid_dt = 0.5;
  bool quiet = false;
};

// Nothing for --help.
std::optional<ExperimentOptions> ParseExperimentOptions(int argc, char** argv) {
  const caging::CommandLine flags("caging-experiment",
                                  "The decision agents under measurement faults, over seeds (docs/experiment.md).",
                                  argc, argv, kFlags);
  if (flags.help_asked()) {
    std::cout << flags.help();
    return std::nullopt;
  }
  ExperimentOptions o;
  o.out_dir = flags.Required("--out");
  const std::string config_path = flags.Required("--config");
  o.seeds = static_cast<long>(flags.GetUint("--seeds", 200));
  if (o.seeds < 1 || o.seeds > 1000000) throw caging::UsageError("--seeds must lie in 1..1000000");
  o.threads = static_cast<long>(flags.GetUint("--threads", 2));
  if (o.threads < 1 || o.threads > 64) throw caging::UsageError("--threads must lie in 1..64");
  o.grid_dt = flags.GetNumber("--grid-dt", 0.5);
  if (o.grid_dt <= 0) {
    throw caging::UsageError("--grid-dt must be a positive number of seconds, got '" + flags.Get("--grid-dt", "") +
                             "'");
  }
  for (const std::string& name : Split(flags.Get("--agents", caging::AgentNames(",")), ',')) {
    AgentKind kind;
    if (!caging::ParseAgentName(name, &kind)) {
      throw caging::UsageError("--agents: '" + name + "' is not one of " + caging::AgentNames());
    }
    if (std::find(o.agents.begin(), o.agents.end(), kind) != o.agents.end()) {
      throw caging::UsageError("--agents: '" + name + "' given twice");
    }
    o.agents.push_back(kind);
  }
  o.scene = caging::LoadScene(config_path);
  for (const std::string& name : Split(flags.Get("--faults", kDefaultFaults), ';')) {
    FailureModel model{name, {}};
    for (const FailureModel& other : o.models) {
      if (other.name == name) throw caging::UsageError("--faults: model '" + name + "' given twice");
    }
    if (name != "none") {
      for (const std::string& spec : SplitSpecs(name)) {
        try {
          MeasurementFault fault = caging::ParseMeasurementFault(spec);
          caging::ValidateFault(fault, o.scene.robots());
          model.faults.push_back(fault);
        } catch (const caging::FaultSpecError& e) {
          throw caging::UsageError(std::string("--faults: ") + e.what());
        }
      }
    }
    o.models.push_back(model);
  }
  if (o.grid_dt < o.scene.dt_s) throw caging::UsageError("--grid-dt must be at least the scene's dt");
  std::error_code error;
  std::filesystem::create_directories(o.out_dir, error);
  if (error) throw caging::UsageError("--out " + o.out_dir + ": cannot create the directory: " + error.message());
  o.quiet = flags.has("--quiet");
  return o;
}

// The time grid the phases are sampled on, as whole control periods (no rounding drift): t_k = k grid_dt up to the
// time limit.
struct TimeGrid {
  std::vector<long> steps;
  std::vector<double> times;
};
TimeGrid MakeTimeGrid(const caging::Scene& scene, double grid_dt) {
  TimeGrid grid;
  const long last_step = std::lround(scene.max_sim_time_s / scene.dt_s) - 1;
  for (long k = 0;; ++k) {
    const long step = std::lround(k * grid_dt / scene.dt_s);
    if (step > last_step) break;
    grid.steps.push_back(step);
    grid.times.push_back(step * scene.dt_s);
  }
  return grid;
}

// Every run of every cell (agent x failure model), seeds 1..N, on `threads` threads; results[cell * seeds + s] is
// seed s + 1's. A run that throws stops them all: std::runtime_error naming its seed.
std::vector<RunResult> RunAll(const ExperimentOptions& o, const TimeGrid& grid, double premature_norm) {
  const long cells = static_cast<long>(o.agents.size() * o.models.size());
  const long total = cells * o.seeds;
  std::vector<RunResult> results(total);
  std::atomic<long> next{0}, done{0};
  std::atomic<bool> failed{false};
  std::string error_text;
  std::mutex error_mutex;
  auto worker = [&]() {
    while (!failed) {
      const long index = next++;
      if (index >= total) return;
      const long cell = index / o.seeds, seed = index % o.seeds + 1;
      try {
        results[index] = RunOne(o.scene, o.agents[cell / o.models.size()], o.models[cell % o.models.size()],
                                static_cast<std::uint64_t>(seed), premature_norm, grid.steps);
      } catch (const std::exception& e) {
        std::lock_guard<std::mutex> lock(error_mutex);
        error_text = "seed " + std::to_string(seed) + ": " + e.what();
        failed = true;
        return;
      }
      const long finished = ++done;
      if (!o.quiet && finished % 100 == 0) std::fprintf(stderr, "caging-experiment: %ld / %ld runs\n", finished, total);
    }
  };
  std::vector<std::thread> pool;
  for (long t = 0; t < o.threads; ++t) pool.emplace_back(worker);
  for (std::thread& t : pool) t.join();
  if (failed) throw std::runtime_error(error_text);
  return results;
}

// DIR/experiment.json (every figure of every cell, the phase statistics on the grid) and DIR/experiment.md (a
// table of the cells), each written whole or not at all.
void WriteReports(const ExperimentOptions& o, const TimeGrid& grid, double premature_norm,
                  const std::vector<RunResult>& results) {
  const long cells = static_cast<long>(o.agents.size() * o.models.size());
  const long seeds = o.seeds;
  std::ostringstream json, md;
  json << "{\n  \"tool\": \"caging-experiment\",\n  \"scene\": " << Quoted(o.scene.name)
       << ",\n  \"seeds\": {\"first\": 1, \"count\": " << seeds
       << "},\n  \"phase_index\": {\"formation\": 0, \"grip\": 1, \"manipulation\": 2, \"waiting\": 3, \"done\": 4},\n"
       << "  \"premature_error_norm\": " << Num(premature_norm) << ",\n  \"time_grid_s\": " << Array(grid.times)
       << ",\n  \"cells\": [\n";
  md << "| agent | failure model | success | premature transition | premature and failed | completion time (s) | "
        "back transitions per run | max phase variance |\n|---|---|---|---|---|---|---|---|\n";
  for (long cell = 0; cell < cells; ++cell) {
    const AgentKind agent = o.agents[cell / o.models.size()];
    const FailureModel& model = o.models[cell % o.models.size()];
    long successes = 0, premature = 0, premature_failed = 0, backs = 0;
    std::vector<double> times;
    std::map<std::string, long> causes;
    for (long s = 0; s < seeds; ++s) {
      const RunResult& r = results[cell * seeds + s];
      successes += r.success;
      premature += r.premature_transitions > 0;
      premature_failed += r.premature_transitions > 0 && !r.success;
      backs += r.back_transitions;
      if (r.success) times.push_back(r.completion_time_s);
      for (const std::string& f : r.failures) ++causes[f];
    }
    const caging::MeanEstimate time = caging::EstimateMean(times);
    const size_t points = grid.steps.size();
    std::vector<double> mean(points), var(points), low(points), high(points), column(seeds);
    double max_var = 0, max_var_high = 0;
    for (size_t k = 0; k < points; ++k) {
      for (long s = 0; s < seeds; ++s) column[s] = results[cell * seeds + s].phase[k];
      const caging::VarianceEstimate v = caging::EstimateVariance(column);
      mean[k] = v.mean;
      var[k] = v.variance;
      low[k] = v.variance_ci95.low;
      high[k] = v.variance_ci95.high;
      if (v.variance > max_var) max_var = v.variance, max_var_high = v.variance_ci95.high;
    }
    json << "    {\"agent\": " << Quoted(caging::AgentName(agent)) << ", \"failure_model\": " << Quoted(model.name)
         << ", \"faults\": [";
    for (size_t f = 0; f < model.faults.size(); ++f) {
      json << (f ? ", " : "") << Quoted(caging::FaultSpecString(model.faults[f]));
    }
    json << "], \"runs\": " << seeds << ",\n     \"success\": " << Rate(successes, seeds)
         << ",\n     \"premature\": " << Rate(premature, seeds)
         << ",\n     \"premature_and_failed\": " << Rate(premature_failed, seeds)
         << ",\n     \"back_transitions_per_run\": " << Num(static_cast<double>(backs) / seeds)
         << ",\n     \"completion_time_s\": {\"n\": " << time.n << ", \"mean\": " << Num(time.mean) << ", \"ci95\": ["
         << Num(time.mean_ci95.low) << ", " << Num(time.mean_ci95.high) << "], \"median\": " << Num(time.median)
         << ", \"median_ci95\": [" << Num(time.median_ci95.low) << ", " << Num(time.median_ci95.high) << "]}"
         << ",\n     \"failures\": {";
    bool first = true;
    for (const auto& [what, count] : causes) {
      json << (first ? "" : ", ") << Quoted(what) << ": " << count;
      first = false;
    }
    json << "},\n     \"phase_mean\": " << Array(mean) << ",\n     \"phase_variance\": " << Array(var)
         << ",\n     \"phase_variance_ci95_low\": " << Array(low) << ",\n     \"phase_variance_ci95_high\": "
         << Array(high) << "}" << (cell + 1 < cells ? "," : "") << "\n";
    char time_text[96] = "-";
    if (time.n > 0) {
      std::snprintf(time_text, sizeof time_text, "%.1f [%.1f, %.1f] (n = %ld)", time.mean, time.mean_ci95.low,
                    time.mean_ci95.high, time.n);
    }
    char tail[96];
    std::snprintf(tail, sizeof tail, "%.2f | %.3f (CI high %.3f)", static_cast<double>(backs) / seeds, max_var,
                  max_var_high);
    md << "| " << caging::AgentName(agent) << " | `" << model.name << "` | " << Percent(successes, seeds) << " | "
       << Percent(premature, seeds) << " | " << Percent(premature_failed, seeds) << " | " << time_text << " | " << tail
       << " |\n";
  }
  json << "  ]\n}\n";
  md << "\n" << seeds << " seeds per row (1.." << seeds << "), scene " << o.scene.name
     << ". Rates with 95 % Wilson intervals, completion time of the successful runs: mean with a 95 % t-interval.\n";
  WriteAtomically((std::filesystem::path(o.out_dir) / "experiment.json").string(), json.str());
  WriteAtomically((std::filesystem::path(o.out_dir) / "experiment.md").string(), md.str());
}

}  // namespace

int main(int argc, char** argv) {
  std::optional<ExperimentOptions> options;
  try {
    options = ParseExperimentOptions(argc, argv);
  } catch (const caging::UsageError& e) {
    std::cerr << "caging-experiment: " << e.what() << " (caging-experiment --help lists the flags)\n";
    return 2;
  } catch (const caging::ConfigError& e) {
    std::cerr << "caging-experiment: " << e.what() << "\n";
    return 2;
  }
  if (!options) return 0;  // --help
  const TimeGrid grid = MakeTimeGrid(options->scene, options->grid_dt);
  // The FSM's flag as an error norm: alpha < alpha_FSM  <=>  |e_S| < -ln(1 - alpha_FSM).
  const double premature_norm = -std::log1p(-options->scene.agent.fsm_alpha_threshold);
  const auto start = std::chrono::steady_clock::now();
  std::vector<RunResult> results;
  try {
    results = RunAll(*options, grid, premature_norm);
  } catch (const std::exception& e) {
    std::cerr << "caging-experiment: a run stopped: " << e.what() << "\n";
    return 3;
  }
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  try {
    WriteReports(*options, grid, premature_norm, results);
  } catch (const std::exception& e) {
    std::cerr << "caging-experiment: " << e.what() << "\n";
    return 3;
  }
  if (!options->quiet) {
    std::fprintf(stderr, "caging-experiment: %zu runs in %.1f s wall (%ld threads)\n", results.size(), wall,
                 options->threads);
  }
  return 0;
}
