// A whole lockstep mission in one process and one thread: every node of the distributed system (the robots, the
// environment, the coordinator and the recorder) over the in-process transport, with no middleware. It writes what
// caging-launch writes from the wire (steps.csv, run.mcap, summary.json), byte for byte what caging-sim writes from
// memory: the nodes compute from what they receive exactly what the one-process Mission computes.
#pragma once

#include <cstdint>
#include <string>

#include "caging/mission/mission_types.h"
#include "caging/scene/scene.h"

namespace caging::nodes {

struct InProcessMission {
  std::string config_path;  // the scene's file (the recording carries it)
  std::string out_dir;      // exists
  AgentKind agent = AgentKind::kDtmc;
  std::uint64_t seed = 0;
  std::string writer;     // the program the recording names
  bool progress = false;  // a progress line on stderr every simulated second
};

// Runs it to its end (or to a numerical fault, which ends it with caging-sim's verdict and is named first among
// the failures). The summary as written.
MissionSummary RunLockstepInProcess(const Scene& scene, const InProcessMission& mission);

}  // namespace caging::nodes
