// The coordinator as a node: the decision agent and the task hierarchy (MissionControl). From the environment's
// measurement of the world (the robots' states it was made from, the object, the proximities and contact forces)
// it computes every robot's wheel torques, broadcasts them, and publishes the phase and what the controller computed
// for each period (a StepStatus); the mission's end as a StepStatus with `finished` set, a last command that stops
// the robots, and a MissionEnd.
//
// Lockstep: the measurement of the period controls it as it is received. Realtime: the process calls a period
// every dt of wall-clock time, as soon as a measurement that came in the period is in, or at the middle of the
// period with the newest. There the coordinator also watches its inputs: a robot whose state is the same in three
// measurements in a row, or the environment silent for more than three periods, is missing, and while one is, no
// control runs: the period is held (the robots are told to hold a safe stop) and the status says who is missing. A
// robot whose state a period used is more than a period old is reported late.
//
// A standby follows the active coordinator's status and takes over, in the same phase and with the mission's clock,
// when that has been silent for more than three periods; the periods of the gap are logged as held
// (replication::CoordinatorLeadership decides). A state file keeps the mission's state (clock, phase, entry times,
// parking slots) across processes: a restarted coordinator resumes the mission.
#pragma once

#include <chrono>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "caging/mission/measurement_faults.h"
#include "caging/mission/mission_control.h"
#include "replication/coordinator_leadership.h"
#include "replication/saved_state.h"
#include "replication/state_file.h"
#include "transport/transport.h"
#include "wire/messages.h"

namespace caging::nodes {

class CoordinatorNode {
 public:
  using Clock = std::chrono::steady_clock;

  struct Options {
    AgentKind agent = AgentKind::kDtmc;
    std::uint64_t seed = 0;
    std::uint32_t id = 1;
    wire::Mode mode = wire::Mode::kLockstep;
    bool standby = false;
    std::string state_file;  // empty: none
  };

  // Where the mission stands for this node.
  enum class Progress {
    kRunning,
    kEnded,           // the mission is over (this node ended it, or, a standby, heard its leader end it)
    kNumericalFault,  // the controller's output was not finite: nothing of it was sent
  };

  struct Figures {
    long received = 0, sent = 0, held_periods = 0, late_periods = 0, rejected_measurements = 0;
    // Realtime: periods controlled, at the middle of the period, with the newest measurement rather than one of
    // this period; and periods whose measurement had a robot's state of the period before (the environment went on
    // without it).
    long stale_measurement_periods = 0, stale_state_periods = 0;
  };

  CoordinatorNode(const Scene& scene, const Options& options, transport::Transport& transport, Clock::time_point now);
  CoordinatorNode(const CoordinatorNode&) = delete;
  CoordinatorNode& operator=(const CoordinatorNode&) = delete;

  // The environment's measurement: lockstep, the one of this period controls it; realtime, the newest is kept.
  void Receive(const msg::TeamMeasurement& measurement, Clock::time_point arrived);
  // Another coordinator's status (realtime): a standby follows the leader by them; a leader steps back for one
  // under a higher term.
  void Receive(const msg::StepStatus& status, Clock::time_point arrived);
  // The measurement faults (drop, stale) of caging-launch --fault, applied from now on to the robots' states it
  // receives, through the core's measurement-failure models.
  void InjectFaults(const std::vector<msg::FaultCommand>& commands);

  // Realtime. A restarted leader resumes the mission from its state file (a standby resumes from the leader).
  void ResumeFromStateFile();
  // Whether a measurement came after `period_start`: one that came before missed its own period; taken as this
  // one's it would keep the control a period behind from then on. (When a sample came is its arrival stamp.)
  bool HasMeasurementSince(Clock::time_point period_start) const {
    return have_measurement_ && environment_heard_ >= period_start;
  }
  // One period, begun at `period_start`, with the inputs at hand.
  Progress RunPeriod(Clock::time_point period_start, Clock::time_point now);

  Progress progress() const { return progress_; }
  bool following() const { return leadership_.following(); }
  // The phase the next period runs in.
  PhaseId phase() const { return control_.phase(); }
  // The next period to be controlled (the number of periods run).
  std::uint64_t tick() const { return tick_; }
  long takeovers() const { return leadership_.takeovers(); }
  const Figures& figures() const { return figures_; }

 private:
  const std::vector<int>& Missing(Clock::time_point now);
  replication::CoordinatorLeadership::EnvironmentHeard EnvironmentAsHeard() const;
  void Resume(const MissionOutcome& outcome, PhaseId decided, Clock::duration since);
  void TakeOver(Clock::duration leader_silent_for);
  void SaveState();
  const TeamState& Measured();
  bool Conclude();
  Progress PeriodOfControl();
  Progress HeldPeriod(const std::vector<int>& missing, std::uint64_t periods_ago = 0);
  void SendCommand(const Eigen::VectorXd& wheel_torques, bool safe_stop, bool finished = false);
  void PublishStatus(const std::vector<int>& missing, std::uint64_t periods_ago = 0);
  bool DropActive(int robot) const;
  Progress Finish();

  const Scene& scene_;
  const Options options_;
  const int n_;
  const std::string name_;
  transport::Transport& transport_;
  MissionControl control_;
  replication::StateFile state_file_;
  replication::SavedMission saved_mission_;  // reused, as saved_ is: a period allocates nothing
  std::vector<double> saved_;
  std::vector<MeasurementFault> measurement_faults_;
  std::uint64_t measurement_seed_ = 0;
  MeasurementChannel measurement_;
  StuckMeasurementCheck stuck_{n_};  // of the team state each control period used

  TeamState team_;
  ObjectState object_;
  wire::LeadFilter environment_lead_;  // the leading environment replica's samples only
  // What the newest measurement was made from, named in the status (the recorder logs exactly those samples).
  std::vector<std::uint64_t> state_tick_ = std::vector<std::uint64_t>(n_);
  std::pair<std::uint32_t, std::uint64_t> environment_round_{0, 0};  // term, tick
  std::vector<std::uint64_t> used_state_tick_ = std::vector<std::uint64_t>(n_);  // realtime: of the period before
  ProximityTable proximity_;
  Eigen::VectorXd contact_;
  std::uint64_t measurement_stamp_ns_ = 0;
  bool have_measurement_ = false;  // one has come: there is a world to control
  std::vector<std::uint64_t> state_stamp_;
  std::vector<int> rounds_unheard_;  // per robot: the measurements in a row that had its state of before
  Clock::time_point environment_heard_;
  StepRecord record_;
  msg::TeamCommand command_;  // reused: its sequences keep their storage
  msg::StepStatus status_;    // reused, likewise
  MissionOutcome outcome_;    // reused, likewise
  std::vector<int> missing_;  // Missing()'s
  std::uint64_t tick_ = 0;
  long gap_periods_ = 0;
  bool resumed_from_state_file_ = false;  // this process was restarted mid-mission
  Progress progress_ = Progress::kRunning;

  replication::CoordinatorLeadership leadership_;
  std::optional<msg::StepStatus> leader_;  // the newest status of the one ahead of all others heard
  std::vector<int> last_missing_;
  Figures figures_;
};

}  // namespace caging::nodes
