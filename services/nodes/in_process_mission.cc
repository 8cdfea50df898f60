#include "nodes/in_process_mission.h"

#include <chrono>
#include <iostream>
#include <memory>
#include <optional>
#include <vector>

#include "caging/io/run_output.h"
#include "nodes/coordinator_node.h"
#include "nodes/environment_node.h"
#include "nodes/recorder_node.h"
#include "nodes/robot_node.h"
#include "transport/in_process.h"

namespace caging::nodes {

MissionSummary RunLockstepInProcess(const Scene& scene, const InProcessMission& mission) {
  using Clock = std::chrono::steady_clock;
  const wire::Mode lockstep = wire::Mode::kLockstep;
  const auto start = Clock::now();
  transport::InProcessTransport transport;
  std::vector<std::unique_ptr<RobotNode>> robots;
  for (int i = 0; i < scene.robots(); ++i) {
    robots.push_back(std::make_unique<RobotNode>(scene, i, std::set<std::uint32_t>{1}, lockstep, "", transport));
  }
  EnvironmentNode environment(scene, lockstep, 1, false, "", transport, start);
  CoordinatorNode coordinator(scene, {mission.agent, mission.seed, 1, lockstep, false, ""}, transport, start);
  RecorderNode recorder(scene, {mission.out_dir, {mission.config_path, mission.agent, mission.seed, mission.writer},
                                lockstep, mission.progress});

  // Who reads what, as over DDS. Arrival times mean nothing in lockstep: the start stands for all of them.
  transport.Subscribe<msg::RobotState>([&](const msg::RobotState& s) { environment.Receive(s, start); });
  transport.Subscribe<msg::TeamMeasurement>([&](const msg::TeamMeasurement& m) {
    coordinator.Receive(m, start);
    recorder.Receive(m);
    recorder.Record(start);
  });
  transport.Subscribe<msg::TeamCommand>([&](const msg::TeamCommand& c) {
    for (const auto& robot : robots) robot->Receive(c);
  });
  transport.Subscribe<msg::StepStatus>([&](const msg::StepStatus& s) {
    recorder.Receive(s, start);
    recorder.Record(start);
  });
  transport.Subscribe<msg::MissionEnd>([&](const msg::MissionEnd& e) { environment.Receive(e); });

  std::optional<NumericalFault> numerical;
  try {
    for (const auto& robot : robots) robot->PublishState(0);
    transport.DeliverAll();  // to the mission's end: every period's samples cause the next's
  } catch (const NumericalFault& e) {
    numerical = e;  // as caging-sim stops at one: the verdict is of the state it arose in
    std::cerr << mission.writer << ": stopped: " << e.what() << "\n";
  }
  recorder.CloseLog();
  const double wall = std::chrono::duration<double>(Clock::now() - start).count();
  MissionSummary summary;
  if (numerical) {
    summary = recorder.SummarizeAtFault(*numerical, mission.agent, mission.seed, wall, {});
    recorder.recording().AddFault(NumericalFaultEvent(*numerical, numerical->step() * scene.dt_s, mission.writer, 1));
    summary.success = false;
    summary.failures.insert(summary.failures.begin(), std::string("numerical fault: ") + numerical->what());
  } else {
    summary = recorder.Summarize(mission.agent, mission.seed, wall, {});
  }
  WriteSummary(mission.out_dir, summary);
  recorder.Finish(summary);
  return summary;
}

}  // namespace caging::nodes
