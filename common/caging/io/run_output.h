// What a run leaves in its output directory: summary.json and the per-step log steps.csv.
//
// Numbers are written with a fixed format ("%.17g" in the summary, "%.10g" in the log), so the same run gives the
// same bytes. Files are written under a temporary name and renamed into place when complete: a reader never sees
// half a file.
#pragma once

#include <cstdio>
#include <string>

#include "caging/mission/mission_types.h"

namespace caging {

// The progress line both runners print: simulated time, phase, alpha, the object's distance to its goal.
std::string ProgressLine(const StepRecord& record, const Eigen::Vector2d& goal);

std::string SummaryJson(const MissionSummary& summary, bool include_wall_time = true);
// Writes DIR/summary.json atomically.
void WriteSummary(const std::string& directory, const MissionSummary& summary);

// Columns: step, t_s, phase, alpha, phase_error; object x, y, vx, vy; per robot i: x, y, theta, u, v, omega (body
// twist), Fx, Fy, Mz (requested body wrench), tau0..tau2 (applied wheel torques); then the active phase's task
// errors: per robot obstacle_margin, collision_margin, permissible_margin (smallest d - d_M), circle error,
// regulation x, y, theta errors, and the cooperative regulation's x, y. A task not in the active phase leaves
// its cells empty.
class StepLogWriter {
 public:
  StepLogWriter(const std::string& directory, int robots);
  ~StepLogWriter();
  StepLogWriter(const StepLogWriter&) = delete;
  StepLogWriter& operator=(const StepLogWriter&) = delete;

  void Append(const StepRecord& record);
  // Flushes and renames steps.csv.partial to steps.csv.
  void Close();

 private:
  std::string final_path_, partial_path_;
  std::FILE* file_ = nullptr;
  int robots_;
  std::string line_;
};

}  // namespace caging
