// The world as a node: it owns the obstacles (FCL shapes) and the caged object with its contacts. For every control
// period it measures every robot's proximity to every obstacle (FCL nearest points) and the contact forces,
// publishes them with the robot states they were made from and the object (one instant of the world in one
// sample), and advances the object.
//
// Lockstep: the period runs when every robot's state of it is in (Receive measures and publishes on the last).
// Realtime: the process calls a period every dt of wall-clock time, once every robot has reported in it or 0.4 of
// the way through it. Replicas: the object's physics runs where the environment runs. A standby replica takes the
// leading replica's object of each period, computes the same contacts from the same states and advances the object
// as the leader does, publishing nothing; when the leader's object does not come it takes over under a term one
// higher (replication::EnvironmentReplica decides; the process only times it).
#pragma once

#include <chrono>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "caging/model/obstacles.h"
#include "caging/model/robot_model.h"
#include "caging/plant/physics.h"
#include "caging/scene/scene.h"
#include "replication/environment_replica.h"
#include "replication/state_file.h"
#include "transport/transport.h"
#include "wire/messages.h"

namespace caging::nodes {

class EnvironmentNode {
 public:
  using Clock = std::chrono::steady_clock;

  // How long a standby waits for the leader's object after its own measurement is due, in periods. The leader
  // publishes within a fraction of a millisecond of the robots' states; past this the period's measurement would
  // come too late for the robots' commands (they wait half a period), so the standby measures itself.
  static constexpr double kLeaderWaitPeriods = 0.3;
  // How far into the period the environment waits for a robot's late state before it measures with the one
  // before. The coordinator waits for the measurement to the middle of the period and the robots for the command
  // until then: measuring at the middle, as they give up, would leave every robot without its command, not only the
  // late one.
  static constexpr double kGiveUpOnLateRobots = 0.4;

  struct Figures {
    long received = 0, sent = 0;
  };

  // `state_file` (empty: none) keeps the object's state across processes.
  EnvironmentNode(const Scene& scene, wire::Mode mode, std::uint32_t replica, bool standby,
                  const std::string& state_file, transport::Transport& transport, Clock::time_point now);
  EnvironmentNode(const EnvironmentNode&) = delete;
  EnvironmentNode& operator=(const EnvironmentNode&) = delete;

  // A restart: the object is where it was, at rest. While the process was down the world stood still for the robots
  // too (each worked out its contact with the object as last seen), and they braked to a stop: an object resumed at
  // its old speed would run into the robots ahead of it. A standby takes the leader's instead. Where it resumed.
  std::optional<Eigen::Vector2d> ResumeFromStateFile();

  // What came, and when. Lockstep: the state that completes the period's measures it.
  void Receive(const msg::RobotState& state, Clock::time_point arrived);
  // Another replica's measurement: a leader ahead of this one is followed; its newest is kept for its object.
  void Receive(const msg::TeamMeasurement& measurement, Clock::time_point arrived);
  // The end of the mission, unless from a coordinator behind the one the robots follow.
  void Receive(const msg::MissionEnd& end);

  // Lockstep: the robots whose state of this period has not come.
  int missing() const { return missing_; }

  // Realtime, once a period: the round begins; its inputs are taken; then the period itself.
  void RoundStarted(Clock::time_point now) { replication_.RoundStarted(now); }
  void InputsTaken(Clock::time_point now) { replication_.InputsTaken(now); }
  // How many robots have not reported in the period begun at `period_start`, but for those silent for more than
  // two periods (killed, frozen): waiting for them would hold the others' measurements to the middle of the period,
  // past when those robots stop waiting for them. A state is of the period when it came after the period's
  // boundary: one of a robot that was late for the period before, taken in after that period's measurement, is not
  // this period's, and measuring as soon as it is in would measure that robot a period behind from then on.
  int LiveRobotsNotFresh(Clock::time_point period_start, Clock::time_point now) const;
  // Until every robot has been heard from once there is no world to measure.
  bool HeardEveryRobot() const;
  bool leading() const { return replication_.leading(); }
  // The leader's period: measured, published, the object advanced.
  void LeadPeriod() { Carry(replication_.LeadPeriod()); }
  // A standby's period: whether the leader's measurement of the period begun at `period_start` is in (what it
  // waits for, up to kLeaderWaitPeriods); then the period, from the leader's object or, the leader's not come
  // (`heard` false), as the replication decides.
  bool HasLeadersMeasurementOf(Clock::time_point period_start);
  void StandbyPeriod(bool heard, Clock::time_point period_start, Clock::time_point now);

  bool finished() const { return finished_; }
  std::uint64_t tick() const { return tick_; }
  long takeovers() const { return replication_.takeovers(); }
  const Figures& figures() const { return figures_; }

 private:
  void MeasureAndAdvance(bool publish);
  void AdvanceFromLeader(const msg::TeamMeasurement& m, int periods);
  bool Taken(const msg::TeamMeasurement& m) const { return adopted_ && adopted_->stamp_ns() == m.stamp_ns(); }
  const std::vector<bool>& ReportedSince(Clock::time_point period_start);
  std::optional<int> PeriodsBeforeLeaders(Clock::time_point period_start);
  void Carry(const replication::EnvironmentReplica::Decision& d);

  const Scene scene_;
  const int n_;
  const wire::Mode mode_;
  const std::uint32_t replica_;
  const std::string name_;
  transport::Transport& transport_;
  RobotinoModel model_;
  ObstacleField obstacles_;
  PhysicsWorld physics_;
  replication::StateFile state_file_;

  replication::EnvironmentReplica replication_;
  std::optional<msg::TeamMeasurement> leader_measurement_;  // the leader's newest
  std::optional<msg::TeamMeasurement> adopted_;             // the last of them whose object was taken
  int periods_since_adopted_ = 0;                           // that the object was advanced over since

  TeamState team_;
  ObjectState object_;
  ProximityTable proximity_;
  Eigen::VectorXd contact_;
  Eigen::Vector2d push_ = Eigen::Vector2d::Zero();
  std::vector<double> saved_object_ = std::vector<double>(2);
  std::vector<bool> have_;                    // lockstep: of this period; realtime: heard from at all
  int missing_;                               // lockstep: robots whose state of this period has not come
  std::vector<msg::RobotState> states_used_;  // each robot's newest, in team_: the measurement carries them
  std::vector<Clock::time_point> heard_;      // when each robot's state last came
  std::vector<bool> reported_;                // whether in this period (ReportedSince)
  msg::TeamMeasurement measurement_;          // reused: its sequences keep their storage
  std::uint64_t tick_ = 0;
  bool finished_ = false;
  wire::LeadFilter followed_;  // of the coordinators the robots' states say they follow, the most advanced
  Figures figures_;
};

}  // namespace caging::nodes
