// caging-replay as a user runs it: a caging-sim run played back over real Fast DDS while caging-monitor watches,
// on a domain id of its own (86), and nothing left behind (no process, no shared-memory file). What arrives on the
// wire is checked against the run's steps.csv, and the replay's pace against the recording's log times.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>

#include <chrono>
#include <cmath>
#include <map>
#include <mutex>
#include <regex>
#include <string>
#include <vector>

#include "bus.h"
#include "caging/io/config.h"
#include "caging/recording/mcap_writer.h"
#include "caging/recording.pb.h"
#include "caging/model/robot_model.h"
#include "caging/recording/run_recording.h"
#include "processes.h"
#include "wire.h"

namespace caging::testing {
namespace {

constexpr int kDomain = 86;

// steps.csv by column name.
class StepsCsv {
 public:
  explicit StepsCsv(const std::string& text) {
    std::istringstream in(text);
    std::string line;
    std::getline(in, line);
    int k = 0;
    for (const std::string& name : Split(line)) column_[name] = k++;
    while (std::getline(in, line)) rows_.push_back(Split(line));
  }
  std::size_t rows() const { return rows_.size(); }
  const std::string& Text(std::size_t row, const std::string& column) const { return rows_.at(row).at(column_.at(column)); }
  double At(std::size_t row, const std::string& column) const { return std::stod(Text(row, column)); }

 private:
  static std::vector<std::string> Split(const std::string& line) {
    std::vector<std::string> cells;
    std::string cell;
    std::istringstream fields(line);
    while (std::getline(fields, cell, ',')) cells.push_back(cell);
    if (!line.empty() && line.back() == ',') cells.push_back("");
    return cells;
  }
  std::map<std::string, int> column_;
  std::vector<std::vector<std::string>> rows_;
};

// The log keeps 10 significant digits.
void ExpectLogged(double value, double logged, const std::string& what) {
  EXPECT_NEAR(value, logged, 1e-9 * std::max(1.0, std::abs(logged))) << what;
}

std::string Hex(std::uint64_t v) {
  char b[20];
  std::snprintf(b, sizeof b, "%016llx", static_cast<unsigned long long>(v));
  return b;
}

// What a test participant on the replay's domain received, each sample as it came.
struct Received {
  std::vector<msg::RobotState> states;
  std::vector<msg::TeamMeasurement> measurements;
  std::vector<msg::StepStatus> statuses;
};

namespace fdds = eprosima::fastdds::dds;

// A reader of the control profile that keeps every sample (KEEP_ALL) instead of the last 8 per instance: what
// this test counts is then what the replay sent, not what a loaded machine let a listener keep up with (a
// keep-last reader whose listener falls 8 samples behind loses the oldest, as the monitor can).
template <class PubSubType>
class KeepAllReader : public fdds::DataReaderListener {
 public:
  using Sample = typename PubSubType::type;
  KeepAllReader(dds::Bus& bus, const std::string& topic) : bus_(bus) {
    fdds::DataReaderQos qos;
    EXPECT_EQ(bus.subscriber()->get_datareader_qos_from_profile("control", qos), ReturnCode_t::RETCODE_OK);
    qos.history().kind = fdds::KEEP_ALL_HISTORY_QOS;
    // A whole paper-scene run per robot; Fast DDS wants max_samples >= max_instances * max_samples_per_instance.
    qos.resource_limits().max_instances = 8;
    qos.resource_limits().max_samples_per_instance = 20000;
    qos.resource_limits().max_samples = 8 * 20000;
    reader_ = bus.subscriber()->create_datareader(bus.TopicFor(topic, new PubSubType()), qos, this,
                                                  fdds::StatusMask::data_available());
    EXPECT_NE(reader_, nullptr) << topic;
  }
  ~KeepAllReader() override {
    if (reader_ == nullptr) return;
    reader_->set_listener(nullptr);
    bus_.subscriber()->delete_datareader(reader_);
  }
  void on_data_available(fdds::DataReader* reader) override {
    Sample sample;
    fdds::SampleInfo info;
    std::lock_guard<std::mutex> lock(mutex_);
    while (reader->take_next_sample(&sample, &info) == ReturnCode_t::RETCODE_OK) {
      if (info.valid_data) samples_.push_back(sample);
    }
  }
  std::vector<Sample> Take() {
    std::lock_guard<std::mutex> lock(mutex_);
    return std::move(samples_);
  }

 private:
  dds::Bus& bus_;
  fdds::DataReader* reader_ = nullptr;
  std::mutex mutex_;
  std::vector<Sample> samples_;
};

// Reads the replay's three control topics until `replay` exits; a reader of each, so that --wait-readers counts it.
Received ReceiveUntilExit(dds::Bus& bus, Process& replay, int* exit_code) {
  KeepAllReader<msg::RobotStatePubSubType> states(bus, wire::kRobotStateTopic);
  KeepAllReader<msg::TeamMeasurementPubSubType> measurements(bus, wire::kEnvironmentTopic);
  KeepAllReader<msg::StepStatusPubSubType> status(bus, wire::kStatusTopic);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  bool exited = false;
  while (!exited && std::chrono::steady_clock::now() < deadline) {
    int status_code = 0;
    // The replay waits for every reader's acknowledgements before it exits: once it has, all has arrived.
    if (waitpid(replay.pid, &status_code, WNOHANG) == replay.pid) {
      replay.pid = -1;
      *exit_code = WIFEXITED(status_code) ? WEXITSTATUS(status_code) : 128 + WTERMSIG(status_code);
      exited = true;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  EXPECT_TRUE(exited) << "caging-replay still running after 120 s";
  return {states.Take(), measurements.Take(), status.Take()};
}

dds::BusOptions TestBus() { return TestBusOptions(kDomain); }

// One caging-sim run of the paper scene for all the tests here.
class Replay : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    run_dir_ = new fs::path(ScratchDirectory("replay_sim"));
    Process sim = Start({Bin("caging-sim"), "--config", ConfigPath("paper_scene.textproto"), "--out", run_dir_->string(),
                         "--quiet"},
                        *run_dir_ / "sim.out");
    sim_exit_ = sim.WaitFor(std::chrono::seconds(60));
  }
  static void TearDownTestSuite() { delete run_dir_; }
  void SetUp() override { ASSERT_EQ(sim_exit_, 0) << ReadFile(*run_dir_ / "sim.out"); }

  static fs::path* run_dir_;
  static int sim_exit_;
};
fs::path* Replay::run_dir_ = nullptr;
int Replay::sim_exit_ = -1;

TEST_F(Replay, TheMonitorWatchesARunPlayedBackAsItsLogHasIt) {
  const std::set<std::string> shm_before = SharedMemoryFiles();
  const fs::path dir = ScratchDirectory("replay_watched");
  const Scene scene = LoadScene(ConfigPath("paper_scene.textproto"));
  const StepsCsv steps(ReadFile(*run_dir_ / "steps.csv"));
  ASSERT_GT(steps.rows(), 1000u);
  const double rate = 20;
  Received got;
  int replay_exit = -1;
  {
    dds::Bus bus("replay-checker", TestBus());
    // The monitor runs until interrupted after the replay ends (its --duration is only a bound).
    Process monitor = Start({Bin("caging-monitor"), "--domain", std::to_string(kDomain), "--json", "--duration", "60"},
                            dir / "monitor.out");
    // Two readers per topic: the monitor's and this test's; the replay starts once both are matched.
    Process replay = Start({Bin("caging-replay"), run_dir_->string(), "--rate", "20", "--wait-readers", "2",
                            "--domain", std::to_string(kDomain)},
                           dir / "replay.out");
    got = ReceiveUntilExit(bus, replay, &replay_exit);
    kill(monitor.pid, SIGINT);
    EXPECT_EQ(monitor.WaitFor(std::chrono::seconds(20)), 0) << ReadFile(dir / "monitor.out");
  }
  const std::string replay_out = ReadFile(dir / "replay.out");
  ASSERT_EQ(replay_exit, 0) << replay_out;
  EXPECT_NE(replay_out.find("played " + std::to_string(steps.rows()) + " periods"), std::string::npos) << replay_out;

  // The monitor: the replay announced itself with the run's config digest, every robot reached the last tick,
  // and the phase it saw last is the end of the mission.
  const std::string monitor_out = ReadFile(dir / "monitor.out");
  std::smatch json;
  ASSERT_TRUE(std::regex_search(monitor_out, json, std::regex("\\{\"domain\": 86.*\\}"))) << monitor_out;
  const std::string report = json.str();
  EXPECT_NE(report.find("{\"name\": \"replay\", \"alive\": "), std::string::npos) << report;
  EXPECT_NE(report.find("\"role\": \"replay\""), std::string::npos) << report;
  EXPECT_NE(report.find("\"config_digest\": \"" + Hex(scene.digest) + "\""), std::string::npos) << report;
  for (int i = 0; i < 3; ++i) {
    EXPECT_NE(report.find("{\"id\": " + std::to_string(i) + ", \"alive\": false, \"last_tick\": " +
                          std::to_string(steps.rows() - 1) + "}"),
              std::string::npos)
        << report;
  }
  EXPECT_NE(report.find("\"phase\": \"done\""), std::string::npos) << report;
  EXPECT_NE(report.find("\"finished\": true"), std::string::npos) << report;
  std::smatch samples;
  ASSERT_TRUE(std::regex_search(report, samples, std::regex("\"caging/robot_state\": \\{\"samples\": ([0-9]+)")));
  // The monitor's readers keep the last 8 samples per robot: on a loaded machine it may miss a few, not most.
  EXPECT_GE(std::stod(samples[1].str()), 0.9 * 3 * steps.rows()) << report;

  // This test's reader: every sample equals its steps.csv row, and (after waiting for the readers) every one
  // arrived, in order.
  EXPECT_EQ(got.states.size(), 3 * steps.rows());
  EXPECT_EQ(got.measurements.size(), steps.rows());
  ASSERT_EQ(got.statuses.size(), steps.rows() + 1) << "a status per period, and the end";
  for (const msg::RobotState& s : got.states) {
    const std::size_t row = s.tick();
    ASSERT_LT(row, steps.rows());
    const std::string r = "r" + std::to_string(s.robot_id()) + "_";
    const std::string at = "tick " + std::to_string(row) + " " + r;
    ExpectLogged(s.q()[0], steps.At(row, r + "x"), at + "x");
    ExpectLogged(s.q()[1], steps.At(row, r + "y"), at + "y");
    ExpectLogged(s.q()[2], steps.At(row, r + "theta"), at + "theta");
    // The wire has the world-frame velocity, the log the body twist.
    const Eigen::Vector3d eta = Rotation(s.q()[2]).transpose() * Eigen::Vector3d(s.qdot()[0], s.qdot()[1], s.qdot()[2]);
    ExpectLogged(eta.x(), steps.At(row, r + "u"), at + "u");
    ExpectLogged(eta.y(), steps.At(row, r + "v"), at + "v");
    ExpectLogged(eta.z(), steps.At(row, r + "omega"), at + "omega");
    for (int w = 0; w < 3; ++w) {
      const double applied = row == 0 ? 0.0 : steps.At(row - 1, r + "tau" + std::to_string(w));
      ExpectLogged(s.applied_wheel_torques()[w], applied, at + "applied torque " + std::to_string(w));
    }
  }
  // The measurement: the object, and the same states (the recording holds no proximities or contact forces).
  for (const msg::TeamMeasurement& m : got.measurements) {
    ExpectLogged(m.object_position()[0], steps.At(m.tick(), "object_x"), "object x");
    ExpectLogged(m.object_velocity()[1], steps.At(m.tick(), "object_vy"), "object vy");
    ASSERT_EQ(m.states().size(), 3u);
    EXPECT_EQ(m.states()[2].robot_id(), 2u);
    ExpectLogged(m.states()[2].q()[1], steps.At(m.tick(), "r2_y"), "robot 2's y in the measurement");
    EXPECT_EQ(m.obstacles(), 0u);
  }
  for (std::size_t j = 0; j + 1 < got.statuses.size(); ++j) {
    const msg::StepStatus& s = got.statuses[j];
    const std::size_t k = s.tick();
    ASSERT_EQ(k, j) << "in order";
    EXPECT_FALSE(s.finished());
    EXPECT_EQ(PhaseName(static_cast<PhaseId>(s.phase())), steps.Text(k, "phase")) << "tick " << k;
    ExpectLogged(s.alpha(), steps.At(k, "alpha"), "alpha at tick " + std::to_string(k));
    ExpectLogged(s.phase_error(), steps.At(k, "phase_error"), "phase error at tick " + std::to_string(k));
    ASSERT_EQ(s.wheel_torques().size(), 9u);
    ExpectLogged(s.wheel_torques()[4], steps.At(k, "r1_tau1"), "commanded torque");
    if (!s.circle().empty()) ExpectLogged(s.circle()[2], steps.At(k, "r2_circle_error"), "circle error");
  }
  const msg::StepStatus& end = got.statuses.back();
  EXPECT_TRUE(end.finished());
  EXPECT_EQ(end.tick(), steps.rows());
  EXPECT_EQ(end.phase(), static_cast<int>(PhaseId::kDone));

  // The pace: the publisher's steady-clock stamps of robot 0 against the log times divided by the rate.
  std::vector<const msg::RobotState*> r0;
  for (const msg::RobotState& s : got.states) {
    if (s.robot_id() == 0) r0.push_back(&s);
  }
  ASSERT_GT(r0.size(), 100u);
  const double log_span_s = steps.At(r0.back()->tick(), "t_s") - steps.At(r0.front()->tick(), "t_s");
  const double wall_span_s = (static_cast<double>(r0.back()->stamp_ns()) - static_cast<double>(r0.front()->stamp_ns())) * 1e-9;
  const double achieved = log_span_s / wall_span_s;
  EXPECT_NEAR(achieved, rate, 0.02 * rate) << "played over " << wall_span_s << " s";
  // And no period far from its due time (the replay sleeps to absolute times from the first period).
  double worst_s = 0;
  for (const msg::RobotState* s : r0) {
    const double due_s = (steps.At(s->tick(), "t_s") - steps.At(r0.front()->tick(), "t_s")) / rate;
    const double at_s = (static_cast<double>(s->stamp_ns()) - static_cast<double>(r0.front()->stamp_ns())) * 1e-9;
    worst_s = std::max(worst_s, std::abs(at_s - due_s));
  }
  EXPECT_LT(worst_s, 0.1) << "a period published more than 100 ms off its due time";
  std::printf("replay at rate %g: achieved %.4f over %.3f s, worst period %.2f ms off its due time\n", rate, achieved,
              wall_span_s, worst_s * 1e3);

  EXPECT_TRUE(ProcessesOnDomain(kDomain).empty());
  EXPECT_EQ(SharedMemoryFilesAddedSince(shm_before), std::set<std::string>{});
}

TEST_F(Replay, AKilledRunsRecordingIsPlayedUpToItsTornEnd) {
  const std::set<std::string> shm_before = SharedMemoryFiles();
  const fs::path dir = ScratchDirectory("replay_killed");
  const std::string whole = ReadFile(*run_dir_ / "run.mcap");
  // Half the file, as a writer killed halfway would leave it: no summary, a torn chunk at the end.
  std::ofstream(dir / "run.mcap", std::ios::binary) << whole.substr(0, whole.size() / 2);
  Received got;
  int replay_exit = -1;
  {
    dds::Bus bus("replay-checker", TestBus());
    Process replay = Start({Bin("caging-replay"), dir.string(), "--rate", "20", "--wait-readers", "1", "--domain",
                            std::to_string(kDomain)},
                           dir / "replay.out");
    got = ReceiveUntilExit(bus, replay, &replay_exit);
  }
  const std::string out = ReadFile(dir / "replay.out");
  ASSERT_EQ(replay_exit, 0) << out;
  EXPECT_NE(out.find("has no /summary"), std::string::npos) << out;
  ASSERT_GT(got.statuses.size(), 1000u);
  // The end says how many periods were played: whole simulated seconds, the chunks end on them.
  const std::size_t periods = got.statuses.back().tick();
  EXPECT_EQ(periods % 100, 0u);
  EXPECT_GT(periods, 1000u);
  EXPECT_LT(periods, 6000u);
  EXPECT_EQ(got.statuses.size(), periods + 1) << "every period and the end";
  EXPECT_TRUE(got.statuses.back().finished());
  EXPECT_NE(got.statuses.back().phase(), static_cast<int>(PhaseId::kDone)) << "the mission did not end";
  EXPECT_TRUE(ProcessesOnDomain(kDomain).empty());
  EXPECT_EQ(SharedMemoryFilesAddedSince(shm_before), std::set<std::string>{});
}

// Bad input: exit code 2, a message naming what is wrong, and nothing published (it fails before the bus exists).
TEST_F(Replay, BadInputIsRefusedNamingIt) {
  const fs::path dir = ScratchDirectory("replay_bad");
  fs::create_directories(dir / "empty");
  fs::create_directories(dir / "text");
  std::ofstream(dir / "text" / "run.mcap") << "step,t_s\n0,0\n";
  fs::create_directories(dir / "foreign");
  {
    McapWriter writer((dir / "foreign" / "run.mcap").string(), {});
    const auto d = recording::RunConfig::descriptor();
    recording::RunConfig config;
    config.set_robots(3);
    writer.Write(writer.AddChannel(writer.AddSchema(d->full_name(), "protobuf", FileDescriptorSetOf(d)), "/config",
                                   "protobuf"),
                 0, 0, config.SerializeAsString());
    writer.Write(writer.AddChannel(writer.AddSchema("geometry_msgs.Pose", "ros2msg", "float64 x"), "/robots/state",
                                   "cdr"),
                 0, 0, "");
  }
  const std::string run = run_dir_->string();
  const std::vector<std::pair<std::vector<std::string>, std::string>> cases = {
      {{}, "the run directory DIR is required"},
      {{(dir / "missing").string()}, (dir / "missing").string() + ": no such directory"},
      {{(dir / "text" / "run.mcap").string()}, "not a directory"},
      {{(dir / "empty").string()}, (dir / "empty" / "run.mcap").string() + ": no recording"},
      {{(dir / "text").string()}, (dir / "text" / "run.mcap").string() + ": not an MCAP file"},
      {{(dir / "foreign").string()}, "channel /robots/state has schema 'geometry_msgs.Pose'"},
      {{run, "--rate", "0"}, "--rate must be a number in (0, 10000]"},
      {{run, "--rate", "-2"}, "got '-2'"},
      {{run, "--rate", "fast"}, "got 'fast'"},
      {{run, "--rate", "nan"}, "got 'nan'"},
      {{run, "--rate", "2x"}, "got '2x'"},
      {{run, "--rate", "1e9"}, "got '1e9'"},
      {{run, "--rate"}, "--rate needs a value"},
      {{run, "--domain", "300"}, "--domain must lie in [0, 232]"},
      {{run, "--profiles", (dir / "none.xml").string()}, (dir / "none.xml").string() + ": no such file"},
      {{run, run}, "one run directory only"},
      {{run, "--speed", "2"}, "unknown argument '--speed'"},
  };
  int k = 0;
  for (const auto& [args, message] : cases) {
    std::vector<std::string> argv = {Bin("caging-replay")};
    argv.insert(argv.end(), args.begin(), args.end());
    const fs::path out = dir / ("case" + std::to_string(k++) + ".out");
    Process replay = Start(argv, out);
    EXPECT_EQ(replay.WaitFor(std::chrono::seconds(20)), 2) << ReadFile(out);
    EXPECT_NE(ReadFile(out).find(message), std::string::npos) << "expected '" << message << "' in: " << ReadFile(out);
  }
  EXPECT_TRUE(ProcessesOnDomain(kDomain).empty());
}

}  // namespace
}  // namespace caging::testing
