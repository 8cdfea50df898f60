// caging-coordinator: the decision agent and the task hierarchy (MissionControl). From the environment's measurement
// of the world (the robots' states it was made from, the object, the proximities and contact forces) it computes
// every robot's wheel torques, broadcasts them, and publishes the phase and what the controller computed for each
// period.
//
//   caging-coordinator --config FILE [--agent dtmc|fsm|dtmc-recovering] [--seed N] [--id ID] [--standby]
//                      [--state-file PATH]
//                      [--mode lockstep|realtime] [--domain D] [--transport shm|udp]
//                      [--discovery-server IP:PORT] [--profiles FILE] [--stats FILE]
//
// Lockstep: period `tick` runs when the measurement of `tick` is in. Realtime (--mode realtime): a period every dt of
// wall-clock time, as soon as a measurement that came in the period is in, or at the middle of the period with the
// newest. There the coordinator also watches its inputs: a robot whose state is the same in three measurements in a
// row, or the environment silent for more than three periods, is missing, and while one is, no control runs: the
// period is held (the robots are told to hold a safe stop) and the status says who is missing.
// A robot whose state a period used is more than a period old is reported late.
//
// --standby: a hot standby. It follows the active coordinator's status and takes over, in the same phase and with
// the mission's clock, when that has been silent for more than three periods; the periods of the gap are logged as
// held. It leads under a term one higher than the leader's (wire::Lead): a coordinator that hears one of a higher
// term steps back to standby, and the robots follow the highest term, so that a leader that was only stalled and
// comes back is never obeyed beside the one that replaced it.
// --state-file keeps the mission's state (clock, phase, entry times, parking slots) across processes: a restarted
// coordinator resumes the mission.
//
// The mission's end is published as a StepStatus with `finished` set. Exit code: 0 when the mission ended (done or
// out of time), 2 bad input, 3 a runtime error or a numerical fault.
#include <algorithm>
#include <iostream>
#include <map>
#include <memory>
#include <optional>
#include <sstream>

#include "caging/mission/measurement_faults.h"
#include "caging/mission/mission_control.h"
#include "replication/coordinator_leadership.h"
#include "replication/saved_state.h"
#include "wire.h"

namespace {

using namespace caging;
using Clock = std::chrono::steady_clock;
using replication::CoordinatorLeadership;

// A robot is missing once its state is the same in this many of the environment's measurements in a row: it has
// missed three rounds. Counted in rounds, not in this process's time, so that a stall of this process (or of the
// environment) does not postpone it (a robot that ran away at a realtime priority, keeping one of two CPUs, held
// this loop up and its detection with it, to some 80 ms), nor makes a robot look silent that was not.
constexpr int kSilentRounds = 3;

replication::ParticipantId Self(std::uint32_t id) {
  return replication::ParticipantId::Member(replication::Role::kCoordinator, id);
}
replication::ParticipantId Environment() {
  return replication::ParticipantId::Member(replication::Role::kEnvironment, 1);
}

struct Options {
  wire::ServiceOptions service;
  AgentKind agent = AgentKind::kDtmc;
  std::uint64_t seed = 0;
  std::uint32_t id = 1;
  wire::Mode mode = wire::Mode::kLockstep;
  bool standby = false;
  std::string state_file;
};

class Coordinator {
 public:
  Coordinator(const Scene& scene, const Options& options)
      : scene_(scene),
        options_(options),
        n_(scene.robots()),
        name_(Self(options.id).Name()),
        control_(scene, options.agent, options.seed),
        bus_(name_, options.service.bus),
        announce_(bus_, wire::kAnnounceTopic, "announce"),
        command_out_(bus_, wire::kCommandTopic, wire::ControlProfile(options.mode)),
        status_out_(bus_, wire::kStatusTopic, "status"),
        mission_end_out_(bus_, wire::kMissionEndTopic, "announce"),
        measurements_(bus_, wire::kEnvironmentTopic, wire::ControlProfile(options.mode)),
        status_in_(options.mode == wire::Mode::kRealtime
                       ? std::make_unique<caging::dds::Reader<msg::StepStatusPubSubType>>(bus_, wire::kStatusTopic,
                                                                                          "watch")
                       : nullptr),
        announcements_(bus_, wire::kAnnounceTopic, "announce"),
        faults_(bus_, name_),
        state_file_(options.state_file),
        team_(scene.robots()),
        contact_(Eigen::VectorXd::Zero(3 * scene.robots())),
        state_stamp_(n_, 0),
        rounds_unheard_(n_, 0),
        leadership_(options.id, options.standby, scene.dt_s, Clock::now()) {
    proximity_.Resize(n_, static_cast<int>(scene.obstacles.size()));
    // Other coordinators' statuses (and this one's own, which the reader gets too) are taken in when a
    // measurement wakes the loop: their arrival stamps say when they came, and waking for them would cost every
    // period a wake-up.
    if (status_in_) {
      std::lock_guard<std::mutex> lock(bus_.mutex());
      status_in_->WakeAfter(0);
    }
    wire::Announce(announce_, Self(options.id), scene.digest);
  }

  // Waits for every robot, the environment and the recorder, all with our scene. 0 ready, 2 a participant with
  // another scene, 3 timeout or interrupted.
  int AwaitParticipants() {
    std::map<std::string, std::uint64_t> digests;
    std::string mismatch;
    auto everyone_announced = [&] {
      std::lock_guard<std::mutex> lock(bus_.mutex());
      for (auto& q = announcements_.queue(); !q.empty(); q.pop_front()) {
        digests[q.front().participant().to_string()] = q.front().config_digest();
        participants_.Add(q.front());
      }
      int expected = 0;
      for (const auto& [who, digest] : digests) {
        if (digest != scene_.digest && mismatch.empty()) {
          std::ostringstream what;
          what << who << " loaded another scene (config digest " << std::hex << digest << ", ours " << scene_.digest
               << "): not starting the mission";
          mismatch = what.str();
        }
        // The robots, the first environment replica and the recorder (a standby environment is not waited for).
        const std::optional<replication::ParticipantId> id = replication::ParticipantId::Parse(who);
        if (id && (id->role == replication::Role::kRobot || id->role == replication::Role::kRecorder ||
                   (id->role == replication::Role::kEnvironment && id->number == 1))) {
          ++expected;
        }
      }
      return expected >= n_ + 2;
    };
    const auto wait_start = Clock::now();
    for (;;) {
      const bool announced = everyone_announced();  // first: a mismatch is reported however far matching got
      if (!mismatch.empty()) {
        std::cerr << name_ << ": " << mismatch << "\n";
        return 2;
      }
      // The status is read by the recorder and, in realtime, this coordinator itself (status_in_, for a
      // standby's sake): without the recorder's reader matched its first periods would go unrecorded. The
      // environment reads the mission's end only.
      const bool end_and_status_read =
          participants_.SomeMatchedBy(mission_end_out_, replication::Role::kEnvironment) &&
          participants_.SomeMatchedBy(status_out_, replication::Role::kRecorder) &&
                                       (!status_in_ || wire::MatchedHere(status_out_));
      if (announced && participants_.EveryRobotMatchedBy(command_out_, n_) && end_and_status_read) {
        std::cerr << name_ << ": all " << n_ + 2 << " participants matched after "
                  << std::chrono::duration<double>(Clock::now() - wait_start).count() << " s\n";
        return 0;
      }
      if (wire::StopRequested() || Clock::now() - wait_start > wire::kStartTimeout) {
        std::cerr << name_ << ": the robots, environment and recorder did not appear (commands "
                  << (participants_.EveryRobotMatchedBy(command_out_, n_) ? "matched by every robot" : "not matched by every robot")
                  << ", mission end and status " << (end_and_status_read ? "matched" : "not matched")
                  << " by the environment, the recorder and this process, " << digests.size() << " participants announced)\n";
        return 3;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
  }

  int RunLockstep() {
    for (;;) {
      fresh_measurement_ = false;
      const bool ready = bus_.WaitUntil(
          [&] {
            Drain(tick_);
            return fresh_measurement_ || wire::StopRequested();
          },
          tick_ == 0 ? wire::kStartTimeout : wire::kStepTimeout);
      if (wire::StopRequested()) return 3;
      if (!ready) {
        std::cerr << name_ << ": the measurement of tick " << tick_ << " missing after 10 s\n";
        return 3;
      }
      const int result = PeriodOfControl();
      if (result != 1) return result == 3 ? 3 : Finish();
    }
  }

  // Control as soon as a measurement that came in the period is in, or at the middle of the period with the newest.
  int RunRealtime() {
    ResumeFromStateFile();
    wire::Period period(scene_.dt_s);
    for (;;) {
      PollFaults();
      // A measurement is the period's when it came after the period's boundary. One that came before missed its
      // own period; taken as this one's it would keep the control a period behind from then on. It is the newest,
      // not a fresh one. (When a sample came is its arrival stamp: wire::Period.)
      auto fresh = [&] { return have_measurement_ && environment_heard_ >= period.start(); };
      bus_.WaitUntil(
          [&] {
            Drain(std::nullopt);
            return wire::StopRequested() || fresh();
          },
          period.NextAt(0.5) - Clock::now());
      if (wire::StopRequested()) return leadership_.following() ? 0 : 3;  // a standby is stopped with the mission
      // What the period is computed from if it is: the newest, which is not this period's when one did not come.
      const bool fresh_measurement = fresh();
      const bool fresh_states = state_tick_ != used_state_tick_;
      // This process itself was held up (descheduled on a busy host, or the whole host stopped): what looks
      // silent may only not have been taken in yet, or its sender held up alike. Silence is counted from now.
      const auto now = Clock::now();
      leadership_.Iteration(now);
      if (leadership_.following()) {
        const CoordinatorLeadership::StandbyDecision d = leadership_.StandbyPeriod(EnvironmentAsHeard(), now);
        if (d.step == CoordinatorLeadership::Step::kEnd) return 0;  // the leader ended the mission
        if (d.entered_cut_off) {
          std::cerr << name_ << ": the leader silent since its tick " << leader_->tick()
                    << ", and no robot heard: cut off from them, not taking over\n";
        }
        if (d.step != CoordinatorLeadership::Step::kTakeOver) {
          period.Wait();
          continue;
        }
        TakeOver(d.leader_silent_for);
      }
      if (have_measurement_) {  // else the first measurement is still on its way
        const std::vector<int> missing = Missing();
        if (missing.empty()) {
          stale_measurement_periods_ += !fresh_measurement;
          stale_state_periods_ += !fresh_states;
        }
        used_state_tick_ = state_tick_;
        const int result = missing.empty() ? PeriodOfControl() : HeldPeriod(missing);
        if (result != 1) return result == 3 ? 3 : Finish();
      }
      // Once per period: the mission's clock is the control periods.
      period.Wait();
    }
  }

  void WriteFigures() {
    wire::WriteFigures(options_.service.stats_file,
                       {{"ticks", static_cast<double>(tick_)},
                        {"samples_sent", static_cast<double>(sent_)},
                        {"samples_received", static_cast<double>(received_)},
                        {"measurements_rejected", static_cast<double>(rejected_measurements_)},
                        {"held_periods", static_cast<double>(held_periods_)},
                        {"takeovers", static_cast<double>(leadership_.takeovers())},
                        {"late_robot_periods", static_cast<double>(late_periods_)},
                        // Realtime: periods controlled, at the middle of the period, with the newest measurement
                        // rather than one of this period; and periods whose measurement had a robot's state of the
                        // period before (the environment went on without it).
                        {"stale_measurement_periods", static_cast<double>(stale_measurement_periods_)},
                        {"stale_state_periods", static_cast<double>(stale_state_periods_)},
                        {"deadline_misses", static_cast<double>(misses_during_mission_)},
                        // From this process's first period of control to the end: the mission without start-up
                        // and shut-down (the launcher's wall_time_s has both).
                        {"mission_wall_time_s", mission_wall_s_},
                        {"mission_cpu_s", mission_cpu_.seconds()},
                        {"deadline_misses_total", static_cast<double>(Misses())}});
  }

 private:
  long Misses() const { return measurements_.deadline_misses(); }

  // Under the bus's lock: takes the measurement, of `wanted` in lockstep, the newest in realtime; and other
  // coordinators' statuses.
  void Drain(std::optional<std::uint64_t> wanted) {
    for (auto& q = measurements_.queue(); !q.empty(); q.pop_front()) {
      const auto& m = q.front();
      ++received_;
      if (wanted && (m.tick() != *wanted || fresh_measurement_)) continue;
      if (const char* wrong = wire::WhatIsWrong(m, n_, proximity_.obstacles())) {
        ++rejected_measurements_;
        std::cerr << name_ << ": rejected the measurement of tick " << m.tick() << ": " << wrong << "\n";
        continue;
      }
      if (!environment_lead_.Accept(wire::LeadOf(m))) continue;
      for (int i = 0; i < n_; ++i) {
        const msg::RobotState& s = m.states()[static_cast<size_t>(i)];
        wire::FromMessage(s, &team_);
        // A robot is heard when its state is new: the environment measures with the newest it has, so a robot
        // that went silent keeps its last state in every measurement.
        rounds_unheard_[i] = s.stamp_ns() != state_stamp_[i] ? 0 : rounds_unheard_[i] + 1;
        state_stamp_[i] = s.stamp_ns();
        state_tick_[i] = s.tick();
      }
      wire::FromMessage(m, &proximity_, &contact_);
      object_ = wire::ObjectOf(m);
      measurement_stamp_ns_ = m.stamp_ns();
      environment_round_ = {m.term(), m.tick()};
      environment_heard_ = m.arrived;
      have_measurement_ = true;
      fresh_measurement_ = true;
    }
    if (!status_in_) return;
    for (auto& q = status_in_->queue(); !q.empty(); q.pop_front()) {
      const auto& s = q.front();
      if (s.coordinator_id() == options_.id) continue;
      const wire::Lead theirs = wire::LeadOf(s);
      switch (leadership_.HearStatus(theirs, s.tick(), s.finished(), s.arrived)) {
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
  }

  // Realtime: who is missing (robots by id, the environment as -1): the environment silent for more than three
  // periods, a robot unheard in the last kSilentRounds measurements. The robots are heard through the
  // environment's measurements: while it is silent nothing is known of them.
  std::vector<int> Missing() const {
    if (leadership_.Silent(environment_heard_, Clock::now())) return {-1};
    std::vector<int> missing;
    for (int i = 0; i < n_; ++i) {
      if (rounds_unheard_[i] >= kSilentRounds) missing.push_back(i);
    }
    return missing;
  }

  // What the coordinator's leadership needs to know of the environment: when its newest measurement came, and
  // whether a robot's state in the last kSilentRounds was new.
  CoordinatorLeadership::EnvironmentHeard EnvironmentAsHeard() const {
    CoordinatorLeadership::EnvironmentHeard heard;
    if (have_measurement_) heard.measurement = environment_heard_;
    heard.robots_heard =
        std::any_of(rounds_unheard_.begin(), rounds_unheard_.end(), [](int r) { return r < kSilentRounds; });
    return heard;
  }

  // The mission as it was left (the leader's last status, or this process's state file) resumes here: the period
  // it was left in is closed here, with the decision drawn there, and the periods that passed since are held, so
  // that the clock stays the wall's and the log shows the gap.
  void Resume(const MissionOutcome& outcome, PhaseId decided, Clock::duration since) {
    control_.ResumeWithinPeriod(outcome, decided);
    tick_ = static_cast<std::uint64_t>(outcome.steps) + 1;  // whoever ran that period commanded it
    const long gap = std::max<long>(0, std::lround(std::chrono::duration<double>(since).count() / scene_.dt_s) - 1);
    gap_periods_ = gap;
  }

  // Once the leadership said to: the mission resumes from the leader's last status.
  void TakeOver(Clock::duration leader_silent_for) {
    const MissionOutcome outcome = wire::OutcomeFromStatus(*leader_, options_.agent, options_.seed, scene_.dt_s);
    Resume(outcome, static_cast<PhaseId>(leader_->next_phase()), leader_silent_for);
    std::cerr << name_ << ": coordinator " << leader_->coordinator_id() << " silent; taking over at tick " << tick_
              << " in phase " << PhaseName(control_.phase()) << " under term " << leadership_.lead().term << " ("
              << gap_periods_
              << " periods held)\n";
  }

  void ResumeFromStateFile() {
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

  // Once the period is controlled (or held), just before its command goes out: the process that saved it is taken
  // to have commanded it, as a leader's last status is at a takeover. Run again on a restart, its command would be
  // refused by the robots ("for another tick") and the mission's clock would end a period behind the wall clock.
  void SaveState() {
    if (options_.state_file.empty()) return;
    replication::SavedMission saved;
    saved.outcome = control_.Outcome();
    saved.decided = control_.decided_phase();
    saved.term = leadership_.lead().term;
    saved.saved_unix_s = std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
    saved.ToValues(&saved_);
    state_file_.Save(saved_);
  }

  // Fault commands for this coordinator: the measurement faults (drop, stale) of caging-launch --fault, applied
  // from now on to the robots' states it receives, through the core's measurement-failure models.
  void PollFaults() {
    std::vector<msg::FaultCommand> commands;
    faults_.Poll(&commands);
    if (commands.empty()) return;
    for (const msg::FaultCommand& c : commands) {
      MeasurementFault f;
      // The fault hook hands on drop and stale only.
      f.kind = ParticipantFaultNamed(c.kind().to_string()) == ParticipantFault::kDrop ? FaultKind::kDrop
                                                                                       : FaultKind::kFreeze;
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
      std::cerr << name_ << ": fault injected: robot " << f.robot << "'s states " << (f.kind == FaultKind::kDrop ? "dropped" : "frozen")
                << " from t=" << f.t0_s << " s to t=" << f.t1_s << " s\n";
      measurement_faults_.push_back(f);
      measurement_seed_ = c.seed();
    }
    measurement_ = MeasurementChannel(n_, measurement_faults_, measurement_seed_);
  }

  // What the deciding part sees of the team: the states received, through the measurement faults if any.
  const TeamState& Measured() {
    if (!measurement_.has_faults()) return team_;
    return measurement_.Observe(control_.steps(), control_.time_s(), team_);
  }

  // Closes the period before with the state it reached. False when the mission is over.
  bool Conclude() {
    if (tick_ == 0) misses_at_start_ = Misses();  // the first control period: the mission runs
    if (!first_period_) first_period_ = Clock::now();  // this process's first (a standby's, at its takeover)
    mission_cpu_.Start();
    if (tick_ > 0) control_.Conclude(team_, object_);
    return !control_.finished();
  }

  // One period from the inputs at hand: 1 it ran, 0 the mission is over, 3 a numerical fault.
  int PeriodOfControl() {
    // A resumed mission first logs the periods nobody controlled.
    for (bool first = true; gap_periods_ > 0; first = false) {
      --gap_periods_;
      // Nobody is missing now: nobody controlled these periods. The one reported is gap_periods_ + 1 before now.
      const int result = HeldPeriod({}, gap_periods_ + 1);
      if (result != 1) return result;
      // A restarted process's writer can match the recorder's reader before that reader has matched it, and a
      // volatile reader drops what comes in between: the periods of the gap would go unrecorded. The rest of
      // the gap waits until the first is acknowledged (up to 2 s). The killed process's own status reader, which
      // a Discovery Server keeps matched until its lease ends, is a best-effort watcher and is not waited for.
      // Not at a takeover: the standby's writer was matched long before.
      if (first && resumed_from_state_file_) status_out_.AwaitAcknowledged();
    }
    if (!Conclude()) return 0;
    const TeamState& measured = Measured();
    stuck_.Observe(measured, scene_.dt_s);
    const ControlOutput& out = control_.Control(measured, object_, proximity_, contact_, &record_);
    // Nothing non-finite is sent to a robot. The record's own figures (the phase error) go out in the status, where
    // the recorder stops the mission on them as caging-sim does (CheckRecordFinite), with the same verdict.
    if (!out.wheel_torques.allFinite() || !out.wrench_body.allFinite()) {
      std::cerr << name_ << ": " << NumericalFault(record_.step, record_.time_s, "controller output").what() << "\n";
      return 3;
    }
    SaveState();
    SendCommand(out.wheel_torques, false);
    PublishStatus({});
    return 1;
  }

  // A period without control: someone is missing, and every robot is told to hold a safe stop; or, reported late
  // (periods_ago > 0), nobody controlled it. That one is over: it is reported, and the robots are sent nothing for
  // it. They take the newest command that answers their state, and such a command, sent with the period's control
  // right behind it, made every robot brake through the first period of a takeover or a restart.
  int HeldPeriod(const std::vector<int>& missing, std::uint64_t periods_ago = 0) {
    if (!Conclude()) return 0;
    if (held_periods_ == 0 || missing != last_missing_) {
      std::cerr << name_ << ": holding at tick " << tick_
                << (missing.empty() ? ": periods nobody controlled (the mission resumes after them)" : ": missing");
      for (int who : missing) {
        std::cerr << " " << (who < 0 ? Environment() : replication::ParticipantId::Robot(who)).Name();
      }
      std::cerr << "\n";
    }
    last_missing_ = missing;
    control_.Hold(&record_);
    stuck_.Forget();
    SaveState();
    if (periods_ago == 0) SendCommand(Eigen::VectorXd::Zero(3 * n_), true);
    PublishStatus(missing, periods_ago);
    ++held_periods_;
    return 1;
  }

  // The team's wheel torques (3 per robot), one sample for all robots.
  void SendCommand(const Eigen::VectorXd& wheel_torques, bool safe_stop, bool finished = false) {
    command_.tick(tick_);
    command_.coordinator_id(leadership_.lead().member);
    command_.coordinator_term(leadership_.lead().term);
    command_.wheel_torques().assign(wheel_torques.data(), wheel_torques.data() + wheel_torques.size());
    command_.state_stamps_ns(state_stamp_);
    wire::SetWorld(object_, contact_, &command_);  // the robots' dynamics need it: they read no measurement
    command_.measurement_stamp_ns(measurement_stamp_ns_);
    command_.safe_stop(safe_stop);
    command_.finished(finished);
    command_.stamp_ns(caging::dds::NowNs());
    command_out_.Write(command_);
  }

  // periods_ago: the period reported is that many before the one the newest samples are of (a period nobody
  // controlled, reported after a restart or a takeover).
  void PublishStatus(const std::vector<int>& missing, std::uint64_t periods_ago = 0) {
    msg::StepStatus s =
        wire::ToStatus(tick_, leadership_.lead(), record_, control_.decided_phase(), control_.Outcome());
    for (int who : missing) {
      if (who < 0) {
        s.environment_missing(true);
      } else {
        s.missing_robots().push_back(who);
      }
    }
    const auto dt_ns = static_cast<std::uint64_t>(scene_.dt_s * 1e9);
    const std::uint64_t now_ns = caging::dds::NowNs();  // same host: one steady clock
    for (int i = 0; i < n_; ++i) {
      // Late: the state used is more than a period old, this period's sample was lost (a drop fault: no new
      // sample came), or the state used is stuck at an old value (the pose of the period before with a velocity
      // that says it moved: a stuck sensor that keeps sending, or a state that missed the period and is used again).
      const bool lost = measurement_.has_faults() && measurement_.faulted(i) && DropActive(i);
      // (Lockstep has no wall-clock period for a state to be late for.)
      const bool old = options_.mode == wire::Mode::kRealtime && now_ns > state_stamp_[i] && now_ns - state_stamp_[i] > dt_ns;
      if (old || lost || stuck_.stuck(i)) s.late_robots().push_back(i);
    }
    if (!s.late_robots().empty()) ++late_periods_;
    // The samples the record of the period is made of (PeriodMatcher). For a period reported late, those of its own
    // period, as every process ticks once a period: with the newest, the record of every period nobody controlled
    // would show the bodies where they came to over all of them.
    const auto back = [periods_ago](std::uint64_t tick) { return tick > periods_ago ? tick - periods_ago : 0; };
    s.state_ticks(state_tick_);
    for (std::uint64_t& t : s.state_ticks()) t = back(t);
    s.environment_term(environment_round_.first);
    s.environment_tick(back(environment_round_.second));
    s.stamp_ns(caging::dds::NowNs());
    status_out_.Write(s);
    sent_ += 2;
    ++tick_;
  }

  bool DropActive(int robot) const {
    const double t = control_.time_s();
    for (const MeasurementFault& f : measurement_faults_) {
      if (f.kind == FaultKind::kDrop && (f.robot == robot || f.robot < 0) && f.t0_s <= t && t < f.t1_s) return true;
    }
    return false;
  }

  int Finish() {
    if (first_period_) mission_wall_s_ = std::chrono::duration<double>(Clock::now() - *first_period_).count();
    mission_cpu_.Stop();
    misses_during_mission_ = Misses() - misses_at_start_;  // before the others stop on the end below
    msg::StepStatus end = wire::ToStatus(tick_, leadership_.lead(), record_, control_.phase(), control_.Outcome());
    end.finished(true);
    end.phase(static_cast<uint8_t>(control_.phase()));
    status_out_.Write(end);
    SendCommand(Eigen::VectorXd::Zero(3 * n_), true, true);  // the robots learn of the end from the commands
    msg::MissionEnd mission_end;
    mission_end.tick(tick_);
    mission_end.coordinator_id(leadership_.lead().member);
    mission_end.coordinator_term(leadership_.lead().term);
    mission_end_out_.Write(mission_end);
    // Let the reliable end-of-mission samples reach every reader before the participant goes.
    status_out_.AwaitAcknowledged();
    command_out_.AwaitAcknowledged();
    mission_end_out_.AwaitAcknowledged();
    return 0;
  }

  const Scene& scene_;
  Options options_;
  const int n_;
  std::string name_;
  MissionControl control_;
  caging::dds::Bus bus_;
  caging::dds::Writer<msg::AnnouncePubSubType> announce_;
  caging::dds::Writer<msg::TeamCommandPubSubType> command_out_;
  caging::dds::Writer<msg::StepStatusPubSubType> status_out_;
  caging::dds::Writer<msg::MissionEndPubSubType> mission_end_out_;
  caging::dds::Reader<msg::TeamMeasurementPubSubType> measurements_;
  // Realtime only: other coordinators' statuses (a standby follows the leader by them; a leader steps back for
  // one under a higher term). A lockstep mission has one coordinator, and delivering its status to itself cost
  // every tick a write and a wake-up on the first CPU.
  std::unique_ptr<caging::dds::Reader<msg::StepStatusPubSubType>> status_in_;
  caging::dds::Reader<msg::AnnouncePubSubType> announcements_;
  wire::Participants participants_;  // announced: whose readers the commands and the status wait for
  wire::FaultHook faults_;
  wire::StateFile state_file_;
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
  bool have_measurement_ = false;   // one has come: there is a world to control
  bool fresh_measurement_ = false;  // lockstep: the one of this tick has come
  std::vector<std::uint64_t> state_stamp_;
  std::vector<int> rounds_unheard_;  // per robot: the measurements in a row that had its state of before
  Clock::time_point environment_heard_;
  StepRecord record_;
  msg::TeamCommand command_;  // reused: its sequences keep their storage
  std::uint64_t tick_ = 0;
  long gap_periods_ = 0;
  bool resumed_from_state_file_ = false;  // this process was restarted mid-mission

  CoordinatorLeadership leadership_;
  std::optional<msg::StepStatus> leader_;   // the newest status of the one ahead of all others heard
  std::vector<int> last_missing_;

  long received_ = 0, sent_ = 0, held_periods_ = 0, late_periods_ = 0, rejected_measurements_ = 0;
  long stale_measurement_periods_ = 0, stale_state_periods_ = 0;
  long misses_at_start_ = 0, misses_during_mission_ = 0;
  std::optional<Clock::time_point> first_period_;
  double mission_wall_s_ = 0;
  wire::MissionCpuTime mission_cpu_;
};

}  // namespace

int main(int argc, char** argv) {
  wire::InstallStopSignals();
  Options options;
  Scene scene;
  try {
    std::vector<std::string> value_flags = wire::ServiceValueFlags();
    for (const char* f : {"--agent", "--seed", "--id", "--mode", "--state-file"}) value_flags.push_back(f);
    const CommandLine flags(argc, argv, value_flags, {"--standby"});
    options.service = wire::ReadServiceOptions(flags);
    scene = wire::LoadServiceScene(options.service.config);
    options.agent = flags.GetAgent("--agent", AgentKind::kDtmc);
    options.seed = flags.GetUint("--seed", scene.agent.default_seed);
    options.id = static_cast<std::uint32_t>(flags.GetUint("--id", 1));
    options.mode = wire::ParseMode(flags.Get("--mode", "lockstep"));
    options.standby = flags.has("--standby");
    options.state_file = flags.Get("--state-file", "");
    if (options.standby && options.mode != wire::Mode::kRealtime) {
      throw UsageError("--standby needs --mode realtime (a lockstep mission stops with any participant)");
    }
    wire::EnterScheduling(options.mode, options.service, Self(options.id).Name());
  } catch (const std::exception& e) {
    std::cerr << "caging-coordinator: " << e.what() << "\n";
    return 2;
  }
  try {
    Coordinator coordinator(scene, options);
    if (const int code = coordinator.AwaitParticipants()) return code;
    const int code = options.mode == wire::Mode::kLockstep ? coordinator.RunLockstep() : coordinator.RunRealtime();
    coordinator.WriteFigures();
    return code;
  } catch (const std::exception& e) {
    std::cerr << "coordinator: " << e.what() << "\n";
    return 3;
  }
}
