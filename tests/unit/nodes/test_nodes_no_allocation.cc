// A realtime mission's periods through every node's step functions allocate nothing but where a phase is entered:
// the robots, the environment and the coordinator on one thread, on a clock of their own, each message handed on as
// it is sent (what the realtime processes do between a sample taken from the wire and the next one written).
#include <gtest/gtest.h>

#include <memory>
#include <string>
#include <vector>

#include "../allocation_counter.h"
#include "node_harness.h"
#include "nodes/coordinator_node.h"
#include "nodes/environment_node.h"
#include "nodes/robot_node.h"

namespace caging::testing {
namespace {

using Clock = std::chrono::steady_clock;

// Hands every message on to its readers at once, as it is sent, with no queue (a queue would allocate). Realtime
// nodes send nothing while they take a message in, so nothing is handed on inside a delivery.
class DirectTransport final : public transport::Transport {
 public:
  std::vector<nodes::RobotNode*> robots;
  nodes::EnvironmentNode* environment = nullptr;
  nodes::CoordinatorNode* coordinator = nullptr;
  Clock::time_point now;

  void Send(const msg::RobotState& s) override { environment->Receive(s, now); }
  void Send(const msg::TeamMeasurement& m) override { coordinator->Receive(m, now); }
  void Send(const msg::TeamCommand& c) override {
    for (nodes::RobotNode* robot : robots) robot->Receive(c);
  }
  void Send(const msg::StepStatus&) override {}
  void Send(const msg::MissionEnd& e) override { environment->Receive(e); }
  std::uint64_t NowNs() override {
    return static_cast<std::uint64_t>(std::chrono::nanoseconds(now.time_since_epoch()).count());
  }
};

class NodesNoAllocationTest : public ::testing::TestWithParam<std::string> {};

TEST_P(NodesNoAllocationTest, ARealtimeMissionsPeriodsDoNotAllocate) {
  const Scene scene = LoadScene(std::string(CAGING_CONFIG_DIR) + "/" + GetParam());
  const wire::Mode realtime = wire::Mode::kRealtime;
  const Clock::time_point t0 = Clock::now();
  DirectTransport transport;
  transport.now = t0;
  std::vector<std::unique_ptr<nodes::RobotNode>> robots;
  for (int i = 0; i < scene.robots(); ++i) {
    robots.push_back(std::make_unique<nodes::RobotNode>(scene, i, std::set<std::uint32_t>{1}, realtime, "", transport));
    transport.robots.push_back(robots.back().get());
  }
  nodes::EnvironmentNode environment(scene, realtime, 1, false, "", transport, t0);
  nodes::CoordinatorNode::Options options;
  options.agent = AgentKind::kFsm;
  options.seed = 1;
  options.mode = realtime;
  nodes::CoordinatorNode coordinator(scene, options, transport, t0);
  transport.environment = &environment;
  transport.coordinator = &coordinator;

  const auto dt = std::chrono::nanoseconds(static_cast<long long>(scene.dt_s * 1e9));
  long periods = 0, allocating = 0, phases_entered = 0;
  std::string first;
  std::optional<std::uint8_t> phase;
  for (std::uint64_t k = 0; coordinator.progress() == nodes::CoordinatorNode::Progress::kRunning && k < 20000; ++k) {
    const Clock::time_point boundary = t0 + static_cast<long>(k) * dt;
    long seen = 0;
    {
      AllocationCounter counter;
      // The robots publish on the boundary; the environment measures once every state is in, the coordinator
      // controls from that measurement, the robots apply the command that answers their states.
      transport.now = boundary + dt / 10;
      environment.RoundStarted(transport.now);
      for (const auto& robot : robots) robot->PublishState(k);
      environment.InputsTaken(transport.now);
      environment.LeadPeriod();
      transport.now = boundary + dt / 5;
      coordinator.RunPeriod(boundary, transport.now);
      for (const auto& robot : robots) robot->RunPeriod();
      seen = counter.count();
    }
    ++periods;
    // The phase the period ran in, as the status of the period said (the coordinator's tick moved on).
    const std::uint8_t now_phase = static_cast<std::uint8_t>(coordinator.phase());
    const bool entered = phase && *phase != now_phase;
    phases_entered += entered;
    phase = now_phase;
    if (seen > 0 && k > 1 && !entered) {
      if (allocating == 0) first = "period " + std::to_string(k) + ": " + std::to_string(seen) + " allocations";
      ++allocating;
    }
  }
  EXPECT_EQ(allocating, 0) << allocating << " of " << periods << " periods allocated, the first at " << first;
  EXPECT_GE(phases_entered, 3) << "the mission did not go through its phases";
  EXPECT_EQ(coordinator.progress(), nodes::CoordinatorNode::Progress::kEnded);
  EXPECT_EQ(coordinator.phase(), PhaseId::kDone) << "after " << periods << " periods";
  for (const auto& robot : robots) EXPECT_EQ(robot->figures().rejected, 0);
}

INSTANTIATE_TEST_SUITE_P(Scenes, NodesNoAllocationTest,
                         ::testing::Values("paper_scene.textproto", "shelves_scene.textproto"));

}  // namespace
}  // namespace caging::testing
