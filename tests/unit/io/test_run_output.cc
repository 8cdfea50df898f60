// The per-step log's numbers: the format run_output.h promises ("%.10g"), cell by cell, for values whose
// shortest form differs from it, so that a faster formatter cannot change a log's bytes. And the verdict of a
// recording that ended before its run did.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "caging/io/config.h"
#include "caging/mission/mission_recorder.h"
#include "caging/model/obstacles.h"
#include "caging/io/run_output.h"
#include "caging/scene/scene.h"
#include "test_files.h"

namespace caging {
namespace {

std::string Printf(double v) {
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "%.10g", v);
  return buffer;
}

std::vector<std::string> Cells(const std::string& line) {
  std::vector<std::string> cells;
  std::stringstream in(line);
  for (std::string cell; std::getline(in, cell, ',');) cells.push_back(cell);
  return cells;
}

TEST(StepLog, WritesEveryNumberAsPrintfPercentPoint10g) {
  const std::vector<double> values = {0.1,      -0.0,      1.0 / 3.0, 2.0 / 3.0, 1e21,     123456789.12345,
                                      1e-5,     1.5e-7,    5e-324,    1e300,     -2.5e-10, 0.000123456789012,
                                      99999.99999, 1e10,   12345678901.0, std::numeric_limits<double>::infinity()};
  const int robots = 2;
  StepRecord record;
  record.step = 7;
  record.time_s = values[0];
  record.alpha = values[1];
  record.phase_error_norm = values[2];
  record.object.position = {values[3], values[4]};
  record.object.velocity = {values[5], values[6]};
  record.held = true;
  record.object_age = 12;
  // Per robot: pose, twist, wrench, torques (12 numbers each): cycle through the values.
  record.pose.resize(3 * robots);
  record.body_twist.resize(3 * robots);
  record.wrench_requested.resize(3 * robots);
  record.wheel_torques.resize(3 * robots);
  std::vector<double> expected = {values[0], values[1], values[2], values[3], values[4], values[5], values[6]};
  size_t next = 7;
  for (int i = 0; i < robots; ++i) {
    for (Eigen::VectorXd* column : {&record.pose, &record.body_twist, &record.wrench_requested, &record.wheel_torques}) {
      for (int k = 0; k < 3; ++k) {
        (*column)(3 * i + k) = values[next++ % values.size()];
      }
    }
  }
  for (int i = 0; i < robots; ++i) {
    for (const Eigen::VectorXd* column : {&record.pose, &record.body_twist, &record.wrench_requested, &record.wheel_torques}) {
      for (int k = 0; k < 3; ++k) expected.push_back((*column)(3 * i + k));
    }
  }

  const std::filesystem::path dir = std::filesystem::temp_directory_path() / ("caging_step_log_" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  {
    StepLogWriter log(dir.string(), robots);
    log.Append(record);
    log.Close();
  }
  std::ifstream in(dir / "steps.csv");
  std::string header, row;
  std::getline(in, header);
  std::getline(in, row);
  std::filesystem::remove_all(dir);

  const std::vector<std::string> cells = Cells(row);
  ASSERT_EQ(cells.size(), Cells(header).size());
  EXPECT_EQ(cells[0], "7");
  EXPECT_EQ(cells[2], "formation");
  // step, t_s, phase, alpha, phase_error, object x, y, vx, vy, then the robots' twelve each.
  std::vector<size_t> positions = {1, 3, 4, 5, 6, 7, 8};
  for (size_t c = 9; c < 9 + 12 * robots; ++c) positions.push_back(c);
  ASSERT_EQ(positions.size(), expected.size());
  for (size_t j = 0; j < positions.size(); ++j) {
    EXPECT_EQ(cells[positions[j]], Printf(expected[j])) << "cell " << positions[j] << " of " << row;
  }
  // The health columns close the row.
  const std::vector<std::string> names = Cells(header);
  ASSERT_GE(names.size(), 2u);
  EXPECT_EQ(names[names.size() - 2], "held");
  EXPECT_EQ(names.back(), "object_age");
  EXPECT_EQ(cells[cells.size() - 2], "1");
  EXPECT_EQ(cells.back(), "12");
}

// A recorder that saw a robot inside an obstacle in the periods it recorded.
struct RecordedPeriods {
  Scene scene = LoadScene(testing::ConfigPath("paper_scene.textproto"));
  MissionRecorder recorder{scene};
  TeamState team{scene.robots()};
  MissionOutcome outcome;
  RecordedPeriods() {
    ObstacleField obstacles(scene.obstacles, scene.obstacle_height_m);
    ProximityTable proximity;
    proximity.Resize(scene.robots(), static_cast<int>(scene.obstacles.size()));
    for (int i = 0; i < scene.robots(); ++i) team.q.segment<3>(3 * i) = scene.robot_start[i];
    team.q.segment<2>(0) = scene.obstacles[0].cylinder.center + Eigen::Vector2d(0.1, 0);  // robot 0 inside the first
    obstacles.QueryAll(team, &proximity);
    recorder.ObserveState(team, ObjectState{scene.object_start}, proximity, PhaseId::kFormation);
    outcome.steps = 500;
    outcome.time_s = 5;
    outcome.phase = PhaseId::kDone;
    outcome.parking_slots = {0, 1, 2};
  }
};

bool Has(const std::vector<std::string>& failures, const std::string& text) {
  return std::any_of(failures.begin(), failures.end(),
                     [&](const std::string& f) { return f.find(text) != std::string::npos; });
}

TEST(Summary, ARecordingThatEndedEarlyJudgesOnlyWhatItRecordedAndSaysSo) {
  RecordedPeriods run;
  const MissionSummary summary = run.recorder.SummarizeRecordedPart(run.outcome, run.scene.robots(), 10, 1.0);
  EXPECT_FALSE(summary.success);
  ASSERT_FALSE(summary.failures.empty());
  EXPECT_EQ(summary.failures[0],
            "the verdict covers only the first 10 of the run's 500 periods: whether the object reached its goal, "
            "the robots parked and the object stayed caged after them is not known");
  EXPECT_TRUE(Has(summary.failures, "a robot penetrated an obstacle")) << "what the recorded periods show is kept";
  EXPECT_FALSE(Has(summary.failures, "not at its goal"));
  EXPECT_FALSE(Has(summary.failures, "parking"));
  EXPECT_FALSE(Has(summary.failures, "not caged")) << "no manipulation period was recorded, none failed";
  EXPECT_EQ(summary.steps, 500);
  EXPECT_EQ(summary.recorded_steps, 10);
  const std::string json = SummaryJson(summary, false);
  EXPECT_NE(json.find("\"recorded_steps\": 10,"), std::string::npos) << json;
  EXPECT_NE(json.find("\"final_object_error_m\": null,"), std::string::npos) << json;
  EXPECT_NE(json.find("\"final_parking_error_m\": null,"), std::string::npos) << json;
}

TEST(Summary, AWholeRecordingJudgesTheFinalStateAndCoversEveryPeriod) {
  RecordedPeriods run;
  const MissionSummary summary =
      run.recorder.Summarize(run.outcome, run.team, ObjectState{run.scene.object_start}, 1.0);
  EXPECT_EQ(summary.recorded_steps, 500);
  EXPECT_TRUE(Has(summary.failures, "object not at its goal"));
  EXPECT_TRUE(Has(summary.failures, "robots not at their parking poses"));
  EXPECT_TRUE(Has(summary.failures, "a robot penetrated an obstacle"));
  EXPECT_TRUE(Has(summary.failures, "object not caged at every step of the manipulation phase"));
  EXPECT_TRUE(std::isfinite(summary.final_object_error_m));
}

}  // namespace
}  // namespace caging

namespace caging {
namespace {

TEST(Summary, ControlCharactersAreEscapedAsJsonSays) {
  MissionSummary summary;
  summary.scene = std::string("tab\there, bell\a, quote\" and backslash\\, delete\x7f");
  summary.failures = {"line\nbreak"};
  const std::string json = SummaryJson(summary, false);
  EXPECT_NE(json.find(R"("scene": "tab\u0009here, bell\u0007, quote\" and backslash\\, delete\u007f")"),
            std::string::npos)
      << json;
  EXPECT_NE(json.find(R"(["line\u000abreak"])"), std::string::npos) << json;
}

TEST(Summary, BytesThatAreNotUtf8AreReplacedAndWellFormedUtf8IsKept) {
  MissionSummary summary;
  // A Latin-1 byte, a lone continuation byte, an overlong '/', a surrogate, past U+10FFFF, a truncated sequence;
  // then two-, three- and four-byte characters.
  summary.scene = std::string("caf\xe9|\x80|\xc0\xaf|\xed\xa0\x80|\xf4\x90\x80\x80|\xe2\x82");
  summary.failures = {"\xc3\xa9 \xe2\x82\xac \xf0\x9f\xa4\x96"};
  const std::string json = SummaryJson(summary, false);
  EXPECT_NE(json.find(R"("scene": "caf\ufffd|\ufffd|\ufffd\ufffd|\ufffd\ufffd\ufffd|\ufffd\ufffd\ufffd\ufffd|\ufffd\ufffd")"),
            std::string::npos)
      << json;
  EXPECT_NE(json.find("[\"\xc3\xa9 \xe2\x82\xac \xf0\x9f\xa4\x96\"]"), std::string::npos) << json;
}

}  // namespace
}  // namespace caging
