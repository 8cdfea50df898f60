#include "nodes/recorder_node.h"

#include <cstdio>

namespace caging::nodes {

namespace {

void TeamOf(const PeriodSamples& t, TeamState* into) {
  for (const auto& [i, s] : t.states) wire::FromMessage(s, into);
}

}  // namespace

RecorderNode::RecorderNode(const Scene& scene, const Options& options)
    : scene_(scene),
      options_(options),
      n_(scene.robots()),
      progress_every_(static_cast<std::uint64_t>(scene.periods_per_second())),
      recording_(options.out_dir, scene_, options.run),
      recorder_(scene_),
      log_(options.out_dir, n_),
      // Realtime: a period waits up to five periods after its status for the samples it names.
      periods_(n_, std::chrono::nanoseconds(static_cast<long long>(5 * scene.dt_s * 1e9))),
      team_state_(n_),
      contact_(Eigen::VectorXd::Zero(3 * n_)) {
  proximity_.Resize(n_, static_cast<int>(scene_.obstacles.size()));
}

void RecorderNode::Receive(const msg::RobotState& state) { periods_.Add(state); }

bool RecorderNode::Receive(const msg::TeamMeasurement& m) {
  if (wire::WhatIsWrong(m, n_, static_cast<int>(scene_.obstacles.size()))) return false;
  if (!environment_lead_.Accept(wire::LeadOf(m))) return false;
  if (options_.mode == wire::Mode::kLockstep) {
    Tick& tick = ticks_[m.tick()];
    tick.measurement = m;
    for (const msg::RobotState& s : m.states()) tick.states[static_cast<int>(s.robot_id())] = s;
  } else {
    periods_.Add(m);
  }
  return true;
}

bool RecorderNode::Receive(const msg::StepStatus& s, Clock::time_point arrived) {
  // A replaced coordinator reports on until it hears of its successor: its statuses, and an end of the mission
  // from it, are not the mission's.
  if (!coordinator_lead_.Accept(wire::LeadOf(s))) return false;
  if (s.finished()) {
    finished_ = s;
  } else if (options_.mode == wire::Mode::kLockstep) {
    ticks_[s.tick()].status = s;
  } else {
    periods_.Add(s, arrived);
  }
  return true;
}

void RecorderNode::Record(Clock::time_point now) {
  if (options_.mode == wire::Mode::kLockstep) {
    RecordLockstepTicks();
  } else {
    RecordRealtimePeriods(now);
  }
}

// Record k needs its status and the states of k + 1 (the torques the robots applied over k).
void RecorderNode::RecordLockstepTicks() {
  if (!observed_initial_ && ticks_.count(0) && CompleteState(ticks_[0])) {
    ObserveState(ticks_[0], PhaseId::kFormation);
    observed_initial_ = true;
  }
  while (observed_initial_ && ticks_.count(next_) && ticks_[next_].status && ticks_.count(next_ + 1) &&
         CompleteState(ticks_[next_ + 1])) {
    Tick& now = ticks_[next_];
    Tick& after = ticks_[next_ + 1];
    WriteRecord(*now.status, now, after, after);
    ticks_.erase(next_);
    ++next_;
  }
}

// Realtime: a period is recorded from the samples its status names (PeriodMatcher).
void RecorderNode::RecordRealtimePeriods(Clock::time_point now) {
  if (!observed_initial_ && CompleteState(periods_.latest())) {
    ObserveState(periods_.latest(), PhaseId::kFormation);
    observed_initial_ = true;
  }
  while (observed_initial_) {
    const std::optional<PeriodMatcher::Period> period = periods_.Next(next_, now);
    if (!period) break;
    const msg::StepStatus& s = period->status;
    if (s.held()) ++held_steps_;
    if (!period->complete) ++incomplete_periods_;
    WriteRecord(s, period->now, period->after, period->now);
    next_ = s.tick() + 1;
  }
}

// The record of one period: the coordinator's account of it, the states at its start (`now`) and the torques the
// robots applied over it (reported with the states of `after`). `observed`: the state the verdict observes at the
// period's end, every sample of it of one period (lockstep: `after`; realtime: `now`, as the measurement of the
// robots' next states is not named yet).
void RecorderNode::WriteRecord(const msg::StepStatus& status, const Tick& now, const Tick& after,
                               const Tick& observed) {
  wire::FromStatus(status, &record_);
  last_recorded_ = status;
  record_.time_s = static_cast<double>(status.tick()) * scene_.dt_s;
  TeamOf(now, &team_state_);
  const ObjectState object = wire::ObjectOf(*now.measurement);
  // The measurement of the period before again (replica, term, tick): nothing newer was measured for this one.
  const auto round = std::make_tuple(now.measurement->replica(), now.measurement->term(), now.measurement->tick());
  record_.object_age = last_round_ == round ? record_.object_age + 1 : 0;
  last_round_ = round;
  FillStateRecord(team_state_, object, &record_);
  for (const auto& [i, s] : after.states) {
    for (int k = 0; k < 3; ++k) record_.wheel_torques(3 * i + k) = s.applied_wheel_torques()[k];
  }
  // Nothing non-finite reaches the recorder or the log: the verdict is then of the state it arose in.
  fault_object_ = object;
  CheckRecordFinite(record_);
  recorder_.ObservePeriod(team_state_, object, record_.phase);
  log_.Append(record_);
  // A phase change shows as a record in another phase than the one before: a period's decision (its status's
  // next_phase) takes effect as the next period begins, and the waiting phase ends only there.
  if (last_phase_ && *last_phase_ != record_.phase) {
    recording_.AddPhaseTransition(record_.time_s, *last_phase_, record_.phase);
  }
  last_phase_ = record_.phase;
  recording_.AddStep(record_);
  if (options_.progress && status.tick() % progress_every_ == 0) {
    std::fputs(ProgressLine(record_, scene_.object_goal).c_str(), stderr);
  }
  ObserveState(observed, record_.phase);
}

bool RecorderNode::CompleteState(const Tick& t) const {
  return static_cast<int>(t.states.size()) == n_ && t.measurement;
}

void RecorderNode::ObserveState(const Tick& t, PhaseId phase) {
  TeamOf(t, &team_state_);
  if (t.measurement) wire::FromMessage(*t.measurement, &proximity_, &contact_);
  recorder_.ObserveState(team_state_, wire::ObjectOf(*t.measurement), proximity_, phase);
}

MissionSummary RecorderNode::SummarizeAtFault(const NumericalFault& fault, AgentKind agent, std::uint64_t seed,
                                              double wall_time_s, const std::vector<FaultReport>& faults) {
  MissionOutcome outcome = wire::OutcomeFromStatus(*last_recorded_, agent, seed, scene_.dt_s);
  outcome.steps = fault.step();
  outcome.time_s = fault.step() * scene_.dt_s;
  MissionSummary summary = recorder_.Summarize(outcome, team_state_, fault_object_, wall_time_s);
  summary.held_steps = held_steps_;
  summary.faults = faults;
  return summary;
}

MissionSummary RecorderNode::Summarize(AgentKind agent, std::uint64_t seed, double wall_time_s,
                                       const std::vector<FaultReport>& faults) {
  MissionSummary summary;
  if (complete()) {
    const Tick& last = options_.mode == wire::Mode::kLockstep ? ticks_[finished_->tick()] : periods_.latest();
    TeamState final_team(n_);
    TeamOf(last, &final_team);
    summary = recorder_.Summarize(wire::OutcomeFromStatus(*finished_, agent, seed, scene_.dt_s), final_team,
                                  last.measurement ? wire::ObjectOf(*last.measurement) : ObjectState{}, wall_time_s);
  } else {
    // Of the run as far as it is known: to its end, or to the last period recorded (its phase entries so far).
    MissionOutcome outcome;
    if (finished_) {
      outcome = wire::OutcomeFromStatus(*finished_, agent, seed, scene_.dt_s);
    } else if (last_recorded_) {
      outcome = wire::OutcomeFromStatus(*last_recorded_, agent, seed, scene_.dt_s);
      outcome.steps = static_cast<long>(next_);
      outcome.time_s = next_ * scene_.dt_s;
    } else {
      outcome.agent = agent;
      outcome.seed = seed;
    }
    summary = recorder_.SummarizeRecordedPart(outcome, n_, static_cast<long>(next_), wall_time_s);
  }
  summary.held_steps = held_steps_;
  summary.faults = faults;
  return summary;
}

void RecorderNode::Finish(const MissionSummary& summary) {
  if (finished_ && last_phase_ && static_cast<PhaseId>(finished_->phase()) != *last_phase_) {
    recording_.AddPhaseTransition(static_cast<double>(finished_->tick()) * scene_.dt_s, *last_phase_,
                                  static_cast<PhaseId>(finished_->phase()));
  }
  for (size_t k = 0; k < summary.faults.size(); ++k) {  // as they ended: detection and recovery known now
    recording_.AddFault(ToFaultEvent(summary.faults[k], static_cast<std::uint32_t>(k + 1)));
  }
  recording_.Finish(summary);
}

}  // namespace caging::nodes
