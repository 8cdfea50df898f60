// A whole lockstep mission of the distributed system's nodes over the in-process transport, against caging-sim run
// as a user runs it: the same steps.csv, the same recording (but /config, which names its writer) and the same
// summary but for its wall time, on every shipped scene with both agents, and at a numerical fault.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <regex>
#include <string>
#include <vector>

#include "../../e2e/sim_runner.h"
#include "../../run_outputs.h"
#include "caging/io/config.h"
#include "nodes/in_process_mission.h"

namespace caging::testing {
namespace {

namespace fs = std::filesystem;

// The nodes' mission on `config` into dir/nodes, caging-sim's into dir/sim; both outputs equal.
// `writer`: the program the nodes' recording names (in /config, and in a fault event).
void ExpectTheNodesRunCagingSimsMission(const std::string& config, const std::string& agent, const fs::path& dir,
                                        const std::string& writer = "in-process") {
  const SimRun sim = RunSim("--config " + config + " --agent " + agent + " --quiet --out " + (dir / "sim").string(),
                            dir / "sim");
  ASSERT_TRUE(sim.exit_code == 0 || sim.exit_code == 1 || sim.exit_code == 3) << sim.stderr_text;
  fs::create_directories(dir / "nodes");
  const Scene scene = LoadScene(config);
  nodes::InProcessMission mission;
  mission.config_path = config;
  mission.out_dir = (dir / "nodes").string();
  mission.agent = agent == "fsm" ? AgentKind::kFsm : AgentKind::kDtmc;
  mission.seed = scene.agent.default_seed;
  mission.writer = writer;
  const MissionSummary summary = nodes::RunLockstepInProcess(scene, mission);
  EXPECT_EQ(summary.success, sim.exit_code == 0);

  const std::string sim_steps = ReadFile(dir / "sim" / "steps.csv");
  ASSERT_GT(sim_steps.size(), 100u);
  EXPECT_TRUE(sim_steps == ReadFile(dir / "nodes" / "steps.csv")) << "the nodes' log differs from caging-sim's";
  EXPECT_EQ(WithoutWallTime(sim.summary), WithoutWallTime(ReadFile(dir / "nodes" / "summary.json")));
  const std::vector<std::string> expected = RecordedMessages(dir / "sim" / "run.mcap");
  const std::vector<std::string> got = RecordedMessages(dir / "nodes" / "run.mcap");
  ASSERT_EQ(expected.size(), got.size());
  for (size_t k = 0; k < expected.size(); ++k) {
    if (expected[k] == got[k]) continue;
    ADD_FAILURE() << "message " << k << " differs: caging-sim's is on " << expected[k].substr(0, 40)
                  << ", the nodes' on " << got[k].substr(0, 40);
    break;
  }
}

struct SceneAndAgent {
  std::string scene, agent;
};

class InProcessMissionTest : public ::testing::TestWithParam<SceneAndAgent> {};

TEST_P(InProcessMissionTest, EqualsCagingSimByteForByte) {
  const SceneAndAgent& p = GetParam();
  ExpectTheNodesRunCagingSimsMission(ConfigPath(p.scene + ".textproto"), p.agent,
                                     ScratchDirectory("in_process_" + p.scene + "_" + p.agent));
}

INSTANTIATE_TEST_SUITE_P(
    ShippedScenes, InProcessMissionTest,
    ::testing::Values(SceneAndAgent{"paper_scene", "dtmc"}, SceneAndAgent{"paper_scene", "fsm"},
                      SceneAndAgent{"paper_scene_4_robots", "dtmc"}, SceneAndAgent{"paper_scene_6_robots", "fsm"},
                      SceneAndAgent{"paper_scene_12_robots", "dtmc"}, SceneAndAgent{"shelves_scene", "dtmc"},
                      SceneAndAgent{"shelves_scene", "fsm"}),
    [](const ::testing::TestParamInfo<SceneAndAgent>& info) { return info.param.scene + "_" + info.param.agent; });

TEST(InProcessMission, ANumericalFaultEndsItWithCagingSimsVerdict) {
  const fs::path dir = ScratchDirectory("in_process_numerical_fault");
  const fs::path config = SceneThatOverflows(dir);
  ASSERT_FALSE(config.empty());
  // The fault's event names the program that stopped: caging-sim's name here, so that the bytes compare.
  ExpectTheNodesRunCagingSimsMission(config.string(), "dtmc", dir, "caging-sim");
  EXPECT_NE(ReadFile(dir / "nodes" / "summary.json").find("numerical fault"), std::string::npos);
}

}  // namespace
}  // namespace caging::testing
