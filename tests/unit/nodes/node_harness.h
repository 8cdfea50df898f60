// What the node tests drive a node with: the in-process transport, with every message a node sends kept for the
// test to look at, and messages made as the other participants would send them.
#pragma once

#include <string>
#include <vector>

#include "caging/io/config.h"
#include "caging/scene/scene.h"
#include "transport/in_process.h"
#include "wire/messages.h"

namespace caging::testing {

// What was sent, by type, in order.
struct Sent {
  std::vector<msg::RobotState> states;
  std::vector<msg::TeamMeasurement> measurements;
  std::vector<msg::TeamCommand> commands;
  std::vector<msg::StepStatus> statuses;
  std::vector<msg::MissionEnd> ends;
};

// An in-process transport whose every message, delivered, lands in `sent`.
class RecordingTransport {
 public:
  RecordingTransport() {
    transport.Subscribe<msg::RobotState>([this](const msg::RobotState& m) { sent.states.push_back(m); });
    transport.Subscribe<msg::TeamMeasurement>([this](const msg::TeamMeasurement& m) { sent.measurements.push_back(m); });
    transport.Subscribe<msg::TeamCommand>([this](const msg::TeamCommand& m) { sent.commands.push_back(m); });
    transport.Subscribe<msg::StepStatus>([this](const msg::StepStatus& m) { sent.statuses.push_back(m); });
    transport.Subscribe<msg::MissionEnd>([this](const msg::MissionEnd& m) { sent.ends.push_back(m); });
  }
  // Delivers what the node sent; the sent messages so far.
  const Sent& Delivered() {
    transport.DeliverAll();
    return sent;
  }
  transport::InProcessTransport transport;
  Sent sent;
};

inline Scene PaperScene() { return LoadScene(std::string(CAGING_CONFIG_DIR) + "/paper_scene.textproto"); }

// Every robot at its start, at rest.
inline TeamState StartingTeam(const Scene& scene) {
  TeamState team(scene.robots());
  for (int i = 0; i < scene.robots(); ++i) team.q.segment<3>(3 * i) = scene.robot_start[static_cast<size_t>(i)];
  return team;
}

}  // namespace caging::testing

#include "caging/model/obstacles.h"

namespace caging::testing {

// The environment's measurement of `team` at period `tick` as replica `replica` under `term` would send it: every
// robot's state stamped `stamps[i]`, the proximities to the scene's obstacles, the object at its start, no contact.
inline msg::TeamMeasurement MeasurementOf(const Scene& scene, const TeamState& team, std::uint64_t tick,
                                          const std::vector<std::uint64_t>& stamps, std::uint32_t replica = 1,
                                          std::uint32_t term = 1) {
  const ObstacleField obstacles(scene.obstacles, scene.obstacle_height_m);
  ProximityTable table;
  table.Resize(scene.robots(), obstacles.size());
  obstacles.QueryAll(team, &table);
  std::vector<msg::RobotState> states;
  for (int i = 0; i < scene.robots(); ++i) {
    states.push_back(wire::ToMessage(i, tick, team, Eigen::Vector3d::Zero(), stamps[static_cast<size_t>(i)]));
  }
  return wire::ToMessage(tick, states, ObjectState{scene.object_start, Eigen::Vector2d::Zero()}, table,
                         Eigen::VectorXd::Zero(3 * scene.robots()), replica, term, stamps.empty() ? 0 : stamps[0]);
}

}  // namespace caging::testing
