// Loading a scene from protobuf text format (schema: idl/caging/config.proto).
//
// Two stages, as every error must name the file and, where known, the line: the parser rejects syntax errors and
// unknown fields; then validation checks ranges (positive radii, dt > 0, ...), non-finite numbers, at least three
// robots, robots not starting inside obstacles, each other or the object, and an object the formation can cage.
// The first problem found is reported as "FILE:LINE:COLUMN: what is wrong" (or "FILE: ..." when the problem has
// no single line, such as a missing section).
//
// Bounds on what a scene may ask, so that no run is without end or fills the disk or the memory: at most
// kMaxSceneRobots robots and kMaxScenePeriods control periods (max_sim_time_s / dt_s). A run's outputs grow with
// periods x robots (steps.csv some 200 bytes a robot a period); its memory as robots^3 (the collision rows).
#pragma once

#include <stdexcept>
#include <string>

#include "caging/scene/scene.h"

namespace caging {

constexpr int kMaxSceneRobots = 64;
constexpr double kMaxScenePeriods = 1e6;

class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Throws ConfigError.
Scene LoadScene(const std::string& path);
Scene ParseScene(const std::string& text, const std::string& name_for_errors);

}  // namespace caging
