// The per-step log's numbers: the format run_output.h promises ("%.10g"), cell by cell, for values whose
// shortest form differs from it, so that a faster formatter cannot change a log's bytes.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "caging/run_output.h"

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

}  // namespace
}  // namespace caging
