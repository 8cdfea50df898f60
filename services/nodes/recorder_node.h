// The recorder as a node: it records a mission from what crosses the wire (the step log, the MCAP recording, the
// verdict), as caging-sim records it from memory, with the same bytes out. It reads the environment's measurements
// (every robot's state of the period with them), the coordinator's statuses and, in realtime, the robots' own
// states; only the leading environment replica's and the leading coordinator's count (wire::LeadFilter).
//
// Lockstep: every process shares the tick, and record k is written once its status and the states of k + 1 (the
// torques the robots applied over k) are in. Realtime: a period is recorded from the samples its status names
// (PeriodMatcher), once they are in or its wait is over.
#pragma once

#include <chrono>
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <tuple>
#include <vector>

#include "caging/io/run_output.h"
#include "caging/mission/mission_recorder.h"
#include "caging/recording/run_recording.h"
#include "caging/scene/scene.h"
#include "nodes/period_matcher.h"
#include "wire/messages.h"

namespace caging::nodes {

class RecorderNode {
 public:
  using Clock = std::chrono::steady_clock;

  struct Options {
    std::string out_dir;  // steps.csv, run.mcap (summary.json: WriteSummary at the end)
    RunInfo run;          // what the recording says made it
    wire::Mode mode = wire::Mode::kLockstep;
    bool progress = false;  // a progress line on stderr every simulated second
  };

  RecorderNode(const Scene& scene, const Options& options);
  RecorderNode(const RecorderNode&) = delete;
  RecorderNode& operator=(const RecorderNode&) = delete;

  // What came. False for a sample that does not count (not the leader's, or not usable by the scene).
  void Receive(const msg::RobotState& state);
  bool Receive(const msg::TeamMeasurement& measurement);
  bool Receive(const msg::StepStatus& status, Clock::time_point arrived);

  // Writes the records whose samples are in (realtime: or whose wait is over at `now`). Throws NumericalFault on a
  // record with a NaN or infinity: the verdict is then of the state it arose in (SummarizeAtFault).
  void Record(Clock::time_point now);

  // The next period whose record is written (the number written).
  std::uint64_t next() const { return next_; }
  // Whether a period has been recorded (the initial state observed).
  bool started() const { return observed_initial_; }
  // The coordinator's end of the mission, if heard.
  const std::optional<msg::StepStatus>& end() const { return finished_; }
  // Whether the mission was recorded to its end.
  bool complete() const { return finished_ && next_ >= finished_->tick(); }
  long incomplete_periods() const { return incomplete_periods_; }
  RunRecording& recording() { return recording_; }

  // The verdict: of the whole mission when it was recorded to its end, else of the periods recorded, and it says
  // so. `faults`: what the launcher injected, with when each was detected and recovered.
  MissionSummary Summarize(AgentKind agent, std::uint64_t seed, double wall_time_s,
                           const std::vector<FaultReport>& faults);
  // The verdict of a mission stopped by a numerical fault in the period being recorded: as caging-sim's, of the
  // state that period began in, with the periods before it done.
  MissionSummary SummarizeAtFault(const NumericalFault& fault, AgentKind agent, std::uint64_t seed,
                                  double wall_time_s, const std::vector<FaultReport>& faults);
  // Closes the step log, and the recording with the summary (and the final phase change, and the faults as they
  // ended).
  void CloseLog() { log_.Close(); }
  void Finish(const MissionSummary& summary);

 private:
  using Tick = PeriodSamples;
  void RecordLockstepTicks();
  void RecordRealtimePeriods(Clock::time_point now);
  void WriteRecord(const msg::StepStatus& status, const Tick& now, const Tick& after, const Tick& observed);
  bool CompleteState(const Tick& t) const;
  void ObserveState(const Tick& t, PhaseId phase);

  const Scene scene_;
  const Options options_;
  const int n_;
  const std::uint64_t progress_every_;

  RunRecording recording_;
  MissionRecorder recorder_;
  StepLogWriter log_;
  std::map<std::uint64_t, Tick> ticks_;  // lockstep
  PeriodMatcher periods_;                // realtime
  std::uint64_t next_ = 0;               // the next tick whose record is written
  std::optional<msg::StepStatus> finished_;
  TeamState team_state_;
  ProximityTable proximity_;
  Eigen::VectorXd contact_;
  StepRecord record_;
  bool observed_initial_ = false;
  std::optional<PhaseId> last_phase_;             // of the last record written
  std::optional<msg::StepStatus> last_recorded_;  // the status of the last record written
  ObjectState fault_object_;  // the object of the period being recorded, for the verdict at a numerical fault
  std::optional<std::tuple<std::uint32_t, std::uint32_t, std::uint64_t>> last_round_;  // its measurement's
  wire::LeadFilter environment_lead_;  // the leading environment replica's samples only
  wire::LeadFilter coordinator_lead_;  // the leading coordinator's statuses only
  long held_steps_ = 0;
  long incomplete_periods_ = 0;  // recorded with the newest seen for a sample that never came
};

}  // namespace caging::nodes
