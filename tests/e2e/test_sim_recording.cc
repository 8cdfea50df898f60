// caging-sim's recording, DIR/run.mcap, as a user gets it: complete after a run, the same bytes for the same seed,
// a readable prefix after the process is killed mid-run, and a clear error when it cannot be written.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <thread>

#include "unit/recording/mcap_test_reader.h"
#include "caging/recording.pb.h"
#include "sim_runner.h"

namespace caging::testing {
namespace {

std::vector<std::string> CsvRow(const std::string& csv, std::size_t row) {
  std::istringstream in(csv);
  std::string line;
  for (std::size_t k = 0; k <= row + 1 && std::getline(in, line);) ++k;  // the header, then rows 0 .. row
  std::vector<std::string> cells;
  std::string cell;
  std::istringstream fields(line);
  while (std::getline(fields, cell, ',')) cells.push_back(cell);
  return cells;
}

std::size_t CsvRows(const std::string& csv) {
  return static_cast<std::size_t>(std::count(csv.begin(), csv.end(), '\n')) - 1;
}

// Every message of the per-period topics against the log row of its step (the log has 10 significant digits).
void ExpectMatchesLog(const McapContents& c, const std::string& csv, std::size_t steps) {
  const auto states = c.On("/robots/state");
  const auto phases = c.On("/phase");
  const auto objects = c.On("/object");
  ASSERT_EQ(states.size(), steps);
  ASSERT_EQ(phases.size(), steps);
  ASSERT_EQ(objects.size(), steps);
  for (std::size_t k = 0; k < steps; k += 97) {
    const std::vector<std::string> row = CsvRow(csv, k);
    recording::RobotStates s;
    ASSERT_TRUE(s.ParseFromString(states[k]->data));
    recording::PhaseStatus p;
    ASSERT_TRUE(p.ParseFromString(phases[k]->data));
    recording::ObjectState o;
    ASSERT_TRUE(o.ParseFromString(objects[k]->data));
    ASSERT_EQ(s.step(), static_cast<long>(k));
    EXPECT_EQ(states[k]->log_time, static_cast<std::uint64_t>(std::llround(std::stod(row[1]) * 1e9)));
    EXPECT_NEAR(p.alpha(), std::stod(row[3]), 1e-9 * std::max(1.0, std::abs(p.alpha())));
    EXPECT_NEAR(o.position().x(), std::stod(row[5]), 1e-8);
    EXPECT_NEAR(s.robots(0).pose().x(), std::stod(row[9]), 1e-8);
    EXPECT_NEAR(s.robots(2).pose().theta_rad(), std::stod(row[35]), 1e-8);
  }
}

TEST(Recording, ACompleteRunIsOnEveryTopicAsTheLogHasIt) {
  const auto out = ScratchPath("recording_full");
  const SimRun run = RunSim("--config " + ConfigPath("paper_scene.textproto") + " --out " + out.string() + " --quiet",
                            out);
  ASSERT_EQ(run.exit_code, 0) << run.stderr_text;
  const McapContents c = ReadMcap(ReadFile(out / "run.mcap"));
  for (const std::string& p : c.problems) ADD_FAILURE() << p;
  ASSERT_TRUE(c.complete);
  const std::size_t steps = CsvRows(run.steps);
  EXPECT_EQ(static_cast<double>(steps), JsonNumber(run.summary, "steps"));
  ExpectMatchesLog(c, run.steps, steps);
  EXPECT_EQ(c.statistics_messages, c.messages.size());
  EXPECT_EQ(c.CountOn("/config"), 1u);
  EXPECT_EQ(c.CountOn("/obstacles"), 1u);
  EXPECT_EQ(c.CountOn("/summary"), 1u);
  EXPECT_EQ(c.CountOn("/faults"), 0u);
  // grip, manipulation, waiting, done, at the times summary.json gives.
  const auto transitions = c.On("/phase/transitions");
  ASSERT_EQ(transitions.size(), 4u);
  recording::PhaseTransition last;
  ASSERT_TRUE(last.ParseFromString(transitions.back()->data));
  EXPECT_EQ(last.to(), recording::PHASE_DONE);
  EXPECT_NEAR(last.time_s(), JsonNumber(run.summary, "sim_time_s"), 1e-9);
  // At most a simulated second per chunk (and the first chunk holds the config and the obstacles).
  EXPECT_GE(c.chunks, static_cast<int>(JsonNumber(run.summary, "sim_time_s")) + 1);
}

TEST(Recording, TheSameSeedGivesTheSameBytes) {
  const auto a = ScratchPath("recording_same_a"), b = ScratchPath("recording_same_b");
  const std::string args = "--config " + ConfigPath("paper_scene.textproto") + " --seed 5 --quiet --out ";
  ASSERT_EQ(RunSim(args + a.string(), a).exit_code, RunSim(args + b.string(), b).exit_code);
  const std::string first = ReadFile(a / "run.mcap");
  ASSERT_GT(first.size(), 1000u);
  EXPECT_TRUE(first == ReadFile(b / "run.mcap"));
}

// Starts caging-sim and kills it (SIGKILL) once run.mcap has reached `bytes`. Returns false if the run ended first.
bool RunAndKill(const std::filesystem::path& out, std::uintmax_t bytes) {
  const std::string config = ConfigPath("paper_scene.textproto");
  const pid_t child = fork();
  if (child == 0) {
    execl(CAGING_SIM_BINARY, CAGING_SIM_BINARY, "--config", config.c_str(), "--out", out.c_str(), "--quiet",
          static_cast<char*>(nullptr));
    _exit(127);
  }
  const auto mcap = out / "run.mcap";
  // Busy polling: the whole run takes a fraction of a second, so a sleeping watcher could miss the middle of it.
  std::error_code error;
  int status = 0;
  while (true) {
    if (std::filesystem::file_size(mcap, error) >= bytes && !error) {
      kill(child, SIGKILL);
      break;
    }
    if (waitpid(child, &status, WNOHANG) == child) return false;  // ended before it was killed
  }
  waitpid(child, &status, 0);
  return WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL;
}

TEST(Recording, AKilledRunLeavesEveryFlushedChunkReadable) {
  const auto reference = ScratchPath("recording_reference");
  const SimRun whole = RunSim("--config " + ConfigPath("paper_scene.textproto") + " --out " + reference.string() +
                                  " --quiet", reference);
  ASSERT_EQ(whole.exit_code, 0);
  const std::uintmax_t whole_size = std::filesystem::file_size(reference / "run.mcap");

  const auto out = ScratchPath("recording_killed");
  bool killed = false;
  for (int attempt = 0; attempt < 5 && !killed; ++attempt) {
    std::filesystem::remove_all(out);
    killed = RunAndKill(out, whole_size / 3);
  }
  ASSERT_TRUE(killed) << "caging-sim finished each time before it could be killed";
  EXPECT_FALSE(std::filesystem::exists(out / "summary.json"));

  const std::string bytes = ReadFile(out / "run.mcap");
  EXPECT_LT(bytes.size(), whole_size);
  const McapContents c = ReadMcap(bytes);
  for (const std::string& p : c.problems) ADD_FAILURE() << p;
  EXPECT_FALSE(c.complete);
  EXPECT_EQ(c.CountOn("/config"), 1u);
  EXPECT_EQ(c.CountOn("/obstacles"), 1u);
  EXPECT_EQ(c.CountOn("/summary"), 0u);
  // What was flushed is there: a third of the file is about a third of the run, all of it equal to the whole run.
  const std::size_t steps = c.CountOn("/robots/state");
  EXPECT_GT(steps, CsvRows(whole.steps) / 4);
  EXPECT_LT(steps, CsvRows(whole.steps));
  EXPECT_EQ(steps % 100, 0u) << "chunks end on simulated seconds";
  ExpectMatchesLog(c, whole.steps, steps);
}

TEST(Recording, ARecordingThatCannotBeWrittenIsAnErrorNamingIt) {
  const auto out = ScratchPath("recording_blocked");
  std::filesystem::create_directories(out / "run.mcap");  // a directory where the file should go
  const SimRun run = RunSim("--config " + ConfigPath("paper_scene.textproto") + " --out " + out.string() +
                                " --quiet", out);
  EXPECT_EQ(run.exit_code, 3);
  EXPECT_NE(run.stderr_text.find((out / "run.mcap").string()), std::string::npos) << run.stderr_text;
}

}  // namespace
}  // namespace caging::testing
