// One Robotino as a node: it owns that robot's dynamics. It publishes its state, takes the team's commands (checked:
// a command for another tick, from a coordinator not among those it accepts, of an earlier leadership term, or
// carrying a NaN or infinity is rejected, counted and never applied), applies its wheel torques (clipped per wheel)
// with the contact force the environment measured, and integrates.
//
// Of several coordinators (a hot standby) it follows the one of the highest leadership term it has heard
// (wire::Lead): a standby that took over, from its first command on, and never again one it replaced, so it never
// applies commands of two in turn.
//
// Lockstep: Receive() applies the command of the period the state last published began, and publishes the next
// state. Realtime: Receive() keeps the newest valid command, and RunPeriod() applies it, or holds a safe stop (the
// robot brakes itself to rest) with no valid command for kStalePeriods periods or when the coordinator says so.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "caging/model/obstacles.h"
#include "caging/model/robot_model.h"
#include "caging/plant/physics.h"
#include "caging/scene/scene.h"
#include "replication/state_file.h"
#include "transport/transport.h"
#include "wire/messages.h"

namespace caging::nodes {

class RobotNode {
 public:
  // Periods a robot goes on with its newest command when no fresh one came, before it brakes to a stop on its own
  // (the coordinator gone): the stop then starts within four periods of the coordinator's last command, inside the
  // five periods a loss must be noticed in. A standby's first command comes in the fourth (it takes over after
  // three silent periods), in time.
  static constexpr int kStalePeriods = 3;

  // This robot's part of a team command.
  struct Command {
    std::uint64_t stamp_ns = 0;
    std::uint64_t state_stamp_ns = 0;        // of the state it answers
    std::uint64_t measurement_stamp_ns = 0;  // of the measurement of that state
    bool safe_stop = false;
    std::array<double, 3> wheel_torques{};
    Eigen::Vector2d contact_force = Eigen::Vector2d::Zero();  // measured from that state
  };

  struct Figures {
    long ticks = 0, sent = 0, received = 0, rejected = 0, stale_periods = 0, safe_stop_periods = 0;
    long coordinator_switches = 0;
    long own_contact_periods = 0;  // realtime periods run on a contact worked out here (no command of the state)
    // The state's stamp to the command applied, and that split into its three legs to show where the time goes:
    // the state to the environment sending its measurement of it, that to the coordinator sending the command,
    // that to the command applied. Every stamp is of the transport's clock.
    std::vector<double> latency_us, to_measurement_us, to_command_us, to_applied_us;
  };

  // `state_file` (empty: none) keeps the robot's physical state across processes: a robot restarted after a crash
  // resumes from it (the hardware does not move back to the scene's start).
  RobotNode(const Scene& scene, int id, std::set<std::uint32_t> coordinators, wire::Mode mode,
            const std::string& state_file, transport::Transport& transport);
  RobotNode(const RobotNode&) = delete;
  RobotNode& operator=(const RobotNode&) = delete;

  // The pose it resumed at from its state file, if it did.
  const std::optional<Eigen::Vector3d>& resumed_pose() const { return resumed_pose_; }

  // Publishes the state at the start of period `tick`.
  void PublishState(std::uint64_t tick);
  // A team command as it came.
  void Receive(const msg::TeamCommand& command);
  // Realtime: one period after the state of `tick` was published, with the command taken since, if any: applied,
  // or a safe stop held.
  void RunPeriod();

  bool finished() const { return finished_; }
  // Whether a command has been applied (the mission runs).
  bool commanded() const { return commanded_; }
  // The tick of the state last published.
  std::uint64_t published_tick() const { return published_tick_; }
  // Realtime: whether a command answering the state last published has been taken (it carries the contact
  // measured from that state).
  bool answered() const { return fresh_ && fresh_->state_stamp_ns == state_stamp_ns_; }
  Figures& figures() { return figures_; }

 private:
  void Apply(const std::array<double, 3>& wheel_torques);
  void RecordLatency(const Command& command);

  const Scene scene_;
  const int id_;
  const wire::Mode mode_;
  const std::string name_;
  const std::set<std::uint32_t> coordinators_;  // whose commands are valid
  transport::Transport& transport_;
  RobotinoModel model_;
  ObstacleField obstacles_;
  PhysicsWorld physics_;  // only for the contacts it works out alone
  replication::StateFile state_file_;
  std::vector<double> saved_;
  std::optional<Eigen::Vector3d> resumed_pose_;

  TeamState team_;  // only this robot's entries are used
  Eigen::Vector3d applied_ = Eigen::Vector3d::Zero();
  Eigen::Vector2d contact_ = Eigen::Vector2d::Zero();
  std::optional<ObjectState> last_object_;  // as the newest command reported it
  std::optional<std::uint64_t> last_command_tick_;
  std::optional<wire::Lead> following_;  // the coordinator whose commands are applied
  std::optional<Command> fresh_;         // taken since the state last published
  std::optional<Command> command_;       // realtime: the newest applied
  long command_age_ = kStalePeriods + 1;  // periods since the last valid command
  std::uint64_t state_stamp_ns_ = 0;
  std::uint64_t published_tick_ = 0;
  bool finished_ = false;
  bool holding_ = false;  // the period just run was a safe stop
  bool commanded_ = false;
  Figures figures_;
};

}  // namespace caging::nodes
