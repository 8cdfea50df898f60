#include "nodes/coordinator_node.h"

#include <algorithm>
#include <cmath>
#include <iostream>

#include "replication/participant.h"
#include "replication/saved_state.h"

namespace caging::nodes {

namespace {

using replication::CoordinatorLeadership;

// A robot is missing once its state is the same in this many of the environment's measurements in a row: it has
// missed three rounds. Counted in rounds, not in this process's time, so that a stall of this process (or of the
// environment) does not postpone it (a robot that ran away at a realtime priority, keeping one of two CPUs, held
// this loop up and its detection with it, to some 80 ms), nor makes a robot look silent that was not.
constexpr int kSilentRounds = 3;

// Who is missing, as the status and the log name them: robots by id, the environment as -1.
constexpr int kEnvironment = -1;

std::string NameOfMissing(int who) {
  using replication::ParticipantId;
  return (who == kEnvironment ? ParticipantId::Member(replication::Role::kEnvironment, 1) : ParticipantId::Robot(who))
      .Name();
}

}  // namespace

CoordinatorNode::CoordinatorNode(const Scene& scene, const Options& options, transport::Transport& transport,
                                 Clock::time_point now)
    : scene_(scene),
      options_(options),
      n_(scene.robots()),
      name_(replication::ParticipantId::Member(replication::Role::kCoordinator, options.id).Name()),
      transport_(transport),
      control_(scene, options.agent, options.seed),
      state_file_(options.state_file),
      team_(scene.robots()),
      contact_(Eigen::VectorXd::Zero(3 * scene.robots())),
      state_stamp_(n_, 0),
      rounds_unheard_(n_, 0),
      leadership_(options.id, options.standby, scene.dt_s, now) {
  proximity_.Resize(n_, static_cast<int>(scene.obstacles.size()));
  missing_.reserve(static_cast<size_t>(n_) + 1);
  last_missing_.reserve(static_cast<size_t>(n_) + 1);
}

void CoordinatorNode::Receive(const msg::TeamMeasurement& m, Clock::time_point arrived) {
  ++figures_.received;
  const bool lockstep = options_.mode == wire::Mode::kLockstep;
  if (progress_ != Progress::kRunning || (lockstep && m.tick() != tick_)) return;
  if (const char* wrong = wire::WhatIsWrong(m, n_, proximity_.obstacles())) {
    ++figures_.rejected_measurements;
    std::cerr << name_ << ": rejected the measurement of tick " << m.tick() << ": " << wrong << "\n";
    return;
  }
  if (!environment_lead_.Accept(wire::LeadOf(m))) return;
  for (int i = 0; i < n_; ++i) {
    const msg::RobotState& s = m.states()[static_cast<size_t>(i)];
    wire::FromMessage(s, &team_);
    // A robot is heard when its state is new: the environment measures with the newest it has, so a robot that
    // went silent keeps its last state in every measurement.
    rounds_unheard_[i] = s.stamp_ns() != state_stamp_[i] ? 0 : rounds_unheard_[i] + 1;
    state_stamp_[i] = s.stamp_ns();
    state_tick_[i] = s.tick();
  }
  wire::FromMessage(m, &proximity_, &contact_);
  object_ = wire::ObjectOf(m);
  measurement_stamp_ns_ = m.stamp_ns();
  environment_round_ = {m.term(), m.tick()};
  environment_heard_ = arrived;
  have_measurement_ = true;
  if (lockstep) progress_ = PeriodOfControl();
}

void CoordinatorNode::Receive(const msg::StepStatus& s, Clock::time_point arrived) {
  if (s.coordinator_id() == options_.id) return;
  const wire::Lead theirs = wire::LeadOf(s);
  switch (leadership_.HearStatus(theirs, s.tick(), s.finished(), arrived)) {
    case CoordinatorLeadership::Heard::kBehind:
    case CoordinatorLeadership::Heard::kEnd:
    case CoordinatorLeadership::Heard::kHeard: break;
    case CoordinatorLeadership::Heard::kNewest: leader_ = s; break;
    case CoordinatorLeadership::Heard::kSteppedBack:
      leader_ = s;
      std::cerr << name_ << ": coordinator " << s.coordinator_id() << " leads under term " << theirs.term
                << " (this one's " << leadership_.lead().term << ") at tick " << s.tick()
                << ": stepping back to standby\n";
      break;
  }
}

void CoordinatorNode::InjectFaults(const std::vector<msg::FaultCommand>& commands) {
  if (commands.empty()) return;
  for (const msg::FaultCommand& c : commands) {
    MeasurementFault f;
    // The fault hook hands on drop and stale only.
    f.kind = ParticipantFaultNamed(c.kind().to_string()) == ParticipantFault::kDrop ? FaultKind::kDrop
                                                                                    : FaultKind::kStale;
    f.robot = c.robot();
    f.t0_s = control_.time_s();
    f.t1_s = f.t0_s + c.duration_s();
    f.probability = f.kind == FaultKind::kDrop ? c.value() : 1.0;
    try {
      ValidateFault(f, n_);
    } catch (const FaultSpecError& e) {
      std::cerr << name_ << ": ignored a measurement fault: " << e.what() << "\n";
      continue;
    }
    std::cerr << name_ << ": fault injected: robot " << f.robot << "'s states "
              << (f.kind == FaultKind::kDrop ? "dropped" : "frozen") << " from t=" << f.t0_s << " s to t=" << f.t1_s
              << " s\n";
    measurement_faults_.push_back(f);
    measurement_seed_ = c.seed();
  }
  measurement_ = MeasurementChannel(n_, measurement_faults_, measurement_seed_);
}

CoordinatorNode::Progress CoordinatorNode::RunPeriod(Clock::time_point period_start, Clock::time_point now) {
  if (progress_ != Progress::kRunning) return progress_;
  // What the period is computed from if it is: the newest, which is not this period's when one did not come.
  const bool fresh_measurement = HasMeasurementSince(period_start);
  const bool fresh_states = state_tick_ != used_state_tick_;
  // This process itself was held up (descheduled on a busy host, or the whole host stopped): what looks silent may
  // only not have been taken in yet, or its sender held up alike. Silence is counted from now.
  leadership_.Iteration(now);
  if (leadership_.following()) {
    const CoordinatorLeadership::StandbyDecision d = leadership_.StandbyPeriod(EnvironmentAsHeard(), now);
    if (d.step == CoordinatorLeadership::Step::kEnd) return progress_ = Progress::kEnded;  // the leader ended it
    if (d.entered_cut_off) {
      std::cerr << name_ << ": the leader silent since its tick " << leader_->tick()
                << ", and no robot heard: cut off from them, not taking over\n";
    }
    if (d.step != CoordinatorLeadership::Step::kTakeOver) return progress_;
    TakeOver(d.leader_silent_for);
  }
  if (!have_measurement_) return progress_;  // the first measurement is still on its way
  const std::vector<int>& missing = Missing(now);
  if (missing.empty()) {
    figures_.stale_measurement_periods += !fresh_measurement;
    figures_.stale_state_periods += !fresh_states;
  }
  used_state_tick_ = state_tick_;
  return progress_ = missing.empty() ? PeriodOfControl() : HeldPeriod(missing);
}

// Realtime: who is missing (robots by id, the environment as kEnvironment): the environment silent for more than
// three periods, a robot unheard in the last kSilentRounds measurements. The robots are heard through the
// environment's measurements: while it is silent nothing is known of them.
const std::vector<int>& CoordinatorNode::Missing(Clock::time_point now) {
  missing_.clear();
  if (leadership_.Silent(environment_heard_, now)) {
    missing_.push_back(kEnvironment);
    return missing_;
  }
  for (int i = 0; i < n_; ++i) {
    if (rounds_unheard_[i] >= kSilentRounds) missing_.push_back(i);
  }
  return missing_;
}

// What the coordinator's leadership needs to know of the environment: when its newest measurement came, and
// whether a robot's state in the last kSilentRounds was new.
CoordinatorLeadership::EnvironmentHeard CoordinatorNode::EnvironmentAsHeard() const {
  CoordinatorLeadership::EnvironmentHeard heard;
  if (have_measurement_) heard.measurement = environment_heard_;
  heard.robots_heard =
      std::any_of(rounds_unheard_.begin(), rounds_unheard_.end(), [](int r) { return r < kSilentRounds; });
  return heard;
}

// The mission as it was left (the leader's last status, or this process's state file) resumes here: the period it
// was left in is closed here, with the decision drawn there, and the periods that passed since are held, so that
// the clock stays the wall's and the log shows the gap.
void CoordinatorNode::Resume(const MissionOutcome& outcome, PhaseId decided, Clock::duration since) {
  control_.ResumeWithinPeriod(outcome, decided);
  tick_ = static_cast<std::uint64_t>(outcome.steps) + 1;  // whoever ran that period commanded it
  gap_periods_ = std::max<long>(0, std::lround(std::chrono::duration<double>(since).count() / scene_.dt_s) - 1);
}

// Once the leadership said to: the mission resumes from the leader's last status.
void CoordinatorNode::TakeOver(Clock::duration leader_silent_for) {
  const MissionOutcome outcome = wire::OutcomeFromStatus(*leader_, options_.agent, options_.seed, scene_.dt_s);
  Resume(outcome, static_cast<PhaseId>(leader_->next_phase()), leader_silent_for);
  std::cerr << name_ << ": coordinator " << leader_->coordinator_id() << " silent; taking over at tick " << tick_
            << " in phase " << PhaseName(control_.phase()) << " under term " << leadership_.lead().term << " ("
            << gap_periods_ << " periods held)\n";
}

void CoordinatorNode::ResumeFromStateFile() {
  if (leadership_.following()) return;  // a standby resumes from the leader
  const auto values = state_file_.Load(replication::SavedMission::Values(n_));
  const auto saved = values ? replication::SavedMission::FromValues(*values, n_) : std::nullopt;
  if (!saved) return;
  resumed_from_state_file_ = true;
  leadership_.ResumeTerm(saved->term);  // the robots follow it still
  const double now_unix_s = std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
  const std::chrono::duration<double> since(std::max(0.0, now_unix_s - saved->saved_unix_s));
  Resume(saved->outcome, saved->decided, std::chrono::duration_cast<Clock::duration>(since));
  std::cerr << name_ << ": resumed the mission from " << options_.state_file << " at tick " << tick_ << " in phase "
            << PhaseName(control_.phase()) << " (" << gap_periods_ << " periods held)\n";
}

// Once the period is controlled (or held), just before its command goes out: the process that saved it is taken to
// have commanded it, as a leader's last status is at a takeover. Run again on a restart, its command would be
// refused by the robots ("for another tick") and the mission's clock would end a period behind the wall clock.
void CoordinatorNode::SaveState() {
  if (options_.state_file.empty()) return;
  control_.CopyOutcomeTo(&saved_mission_.outcome);
  saved_mission_.decided = control_.decided_phase();
  saved_mission_.term = leadership_.lead().term;
  saved_mission_.saved_unix_s =
      std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
  saved_mission_.ToValues(&saved_);
  state_file_.Save(saved_);
}

// What the deciding part sees of the team: the states received, through the measurement faults if any.
const TeamState& CoordinatorNode::Measured() {
  if (!measurement_.has_faults()) return team_;
  return measurement_.Observe(control_.steps(), control_.time_s(), team_);
}

// Closes the period before with the state it reached. False when the mission is over.
bool CoordinatorNode::Conclude() {
  if (tick_ > 0) control_.Conclude(team_, object_);
  return !control_.finished();
}

// One period from the inputs at hand.
CoordinatorNode::Progress CoordinatorNode::PeriodOfControl() {
  // A resumed mission first logs the periods nobody controlled.
  for (bool first = true; gap_periods_ > 0; first = false) {
    --gap_periods_;
    // Nobody is missing now: nobody controlled these periods. The one reported is gap_periods_ + 1 before now.
    const Progress held = HeldPeriod({}, gap_periods_ + 1);
    if (held != Progress::kRunning) return held;
    // A restarted process's writer can match the recorder's reader before that reader has matched it, and a
    // volatile reader drops what comes in between: the periods of the gap would go unrecorded. The rest of the gap
    // waits until the first is delivered (up to 2 s). The killed process's own status reader, which a Discovery
    // Server keeps matched until its lease ends, is a best-effort watcher and is not waited for. Not at a
    // takeover: the standby's writer was matched long before.
    if (first && resumed_from_state_file_) transport_.AwaitDelivered(transport::Transport::Topic::kStatus);
  }
  if (!Conclude()) return Finish();
  const TeamState& measured = Measured();
  stuck_.Observe(measured, scene_.dt_s);
  const ControlOutput& out = control_.Control(measured, object_, proximity_, contact_, &record_);
  // Nothing non-finite is sent to a robot. The record's own figures (the phase error) go out in the status, where
  // the recorder stops the mission on them as caging-sim does (CheckRecordFinite), with the same verdict.
  if (!out.wheel_torques.allFinite() || !out.wrench_body.allFinite()) {
    std::cerr << name_ << ": " << NumericalFault(record_.step, record_.time_s, "controller output").what() << "\n";
    return Progress::kNumericalFault;
  }
  SaveState();
  SendCommand(out.wheel_torques, false);
  PublishStatus({});
  return Progress::kRunning;
}

// A period without control: someone is missing, and every robot is told to hold a safe stop; or, reported late
// (periods_ago > 0), nobody controlled it. That one is over: it is reported, and the robots are sent nothing for
// it. They take the newest command that answers their state, and such a command, sent with the period's control
// right behind it, made every robot brake through the first period of a takeover or a restart.
CoordinatorNode::Progress CoordinatorNode::HeldPeriod(const std::vector<int>& missing, std::uint64_t periods_ago) {
  if (!Conclude()) return Finish();
  if (figures_.held_periods == 0 || missing != last_missing_) {
    std::cerr << name_ << ": holding at tick " << tick_
              << (missing.empty() ? ": periods nobody controlled (the mission resumes after them)" : ": missing");
    for (int who : missing) std::cerr << " " << NameOfMissing(who);
    std::cerr << "\n";
  }
  last_missing_ = missing;
  control_.Hold(&record_);
  stuck_.Forget();
  SaveState();
  if (periods_ago == 0) SendCommand(Eigen::VectorXd::Zero(3 * n_), true);
  PublishStatus(missing, periods_ago);
  ++figures_.held_periods;
  return Progress::kRunning;
}

// The team's wheel torques (3 per robot), one sample for all robots.
void CoordinatorNode::SendCommand(const Eigen::VectorXd& wheel_torques, bool safe_stop, bool finished) {
  command_.tick(tick_);
  command_.coordinator_id(leadership_.lead().member);
  command_.coordinator_term(leadership_.lead().term);
  command_.wheel_torques().assign(wheel_torques.data(), wheel_torques.data() + wheel_torques.size());
  command_.state_stamps_ns(state_stamp_);
  wire::SetWorld(object_, contact_, &command_);  // the robots' dynamics need it: they read no measurement
  command_.measurement_stamp_ns(measurement_stamp_ns_);
  command_.safe_stop(safe_stop);
  command_.finished(finished);
  command_.stamp_ns(transport_.NowNs());
  transport_.Send(command_);
}

// periods_ago: the period reported is that many before the one the newest samples are of (a period nobody
// controlled, reported after a restart or a takeover).
void CoordinatorNode::PublishStatus(const std::vector<int>& missing, std::uint64_t periods_ago) {
  control_.CopyOutcomeTo(&outcome_);
  msg::StepStatus& s = status_;  // reused: its sequences keep their storage
  wire::ToStatus(tick_, leadership_.lead(), record_, control_.decided_phase(), outcome_, &s);
  for (int who : missing) {
    if (who == kEnvironment) {
      s.environment_missing(true);
    } else {
      s.missing_robots().push_back(who);
    }
  }
  const auto dt_ns = static_cast<std::uint64_t>(scene_.dt_s * 1e9);
  const std::uint64_t now_ns = transport_.NowNs();  // the clock the states were stamped with
  for (int i = 0; i < n_; ++i) {
    // Late: the state used is more than a period old, this period's sample was lost (a drop fault: no new sample
    // came), or the state used is stuck at an old value (the pose of the period before with a velocity that says
    // it moved: a stuck sensor that keeps sending, or a state that missed the period and is used again).
    const bool lost = measurement_.has_faults() && measurement_.faulted(i) && DropActive(i);
    // (Lockstep has no wall-clock period for a state to be late for.)
    const bool old = options_.mode == wire::Mode::kRealtime && now_ns > state_stamp_[i] &&
                     now_ns - state_stamp_[i] > dt_ns;
    if (old || lost || stuck_.stuck(i)) s.late_robots().push_back(i);
  }
  if (!s.late_robots().empty()) ++figures_.late_periods;
  // The samples the record of the period is made of (PeriodMatcher). For a period reported late, those of its own
  // period, as every process ticks once a period: with the newest, the record of every period nobody controlled
  // would show the bodies where they came to over all of them.
  const auto back = [periods_ago](std::uint64_t tick) { return tick > periods_ago ? tick - periods_ago : 0; };
  s.state_ticks(state_tick_);
  for (std::uint64_t& t : s.state_ticks()) t = back(t);
  s.environment_term(environment_round_.first);
  s.environment_tick(back(environment_round_.second));
  s.stamp_ns(transport_.NowNs());
  transport_.Send(s);
  figures_.sent += 2;
  ++tick_;
}

bool CoordinatorNode::DropActive(int robot) const {
  const double t = control_.time_s();
  for (const MeasurementFault& f : measurement_faults_) {
    if (f.kind == FaultKind::kDrop && (f.robot == robot || f.robot < 0) && f.t0_s <= t && t < f.t1_s) return true;
  }
  return false;
}

CoordinatorNode::Progress CoordinatorNode::Finish() {
  msg::StepStatus end = wire::ToStatus(tick_, leadership_.lead(), record_, control_.phase(), control_.Outcome());
  end.finished(true);
  end.phase(static_cast<uint8_t>(control_.phase()));
  transport_.Send(end);
  SendCommand(Eigen::VectorXd::Zero(3 * n_), true, true);  // the robots learn of the end from the commands
  msg::MissionEnd mission_end;
  mission_end.tick(tick_);
  mission_end.coordinator_id(leadership_.lead().member);
  mission_end.coordinator_term(leadership_.lead().term);
  transport_.Send(mission_end);
  // Let the reliable end-of-mission samples reach every reader before the participant goes.
  using Topic = transport::Transport::Topic;
  for (Topic topic : {Topic::kStatus, Topic::kCommand, Topic::kMissionEnd}) transport_.AwaitDelivered(topic);
  return Progress::kEnded;
}

}  // namespace caging::nodes
