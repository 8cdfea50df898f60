// caging-environment: the world. It owns the obstacles (FCL shapes from the config) and the caged object with its
// contacts: for every control period it measures every robot's proximity to every obstacle (FCL nearest points)
// and the contact forces, publishes them, and advances the object.
//
//   caging-environment --config FILE [--mode lockstep|realtime] [--replica R] [--standby] [--state-file PATH]
//                      [--domain D] [--transport shm|udp] [--discovery-server IP:PORT] [--profiles FILE]
//                      [--stats FILE]
//
// --state-file keeps the object's state across processes: an environment restarted after a crash resumes the
// object where it was.
// Lockstep: period `tick` runs when every robot's state for `tick` is in. Realtime (--mode realtime): a period every
// dt of wall-clock time with the newest state of each robot, as soon as every robot has reported since the last
// one (or 0.4 of the way through the period). Every measurement carries the robot states it was
// made from and the object, so that its readers have one instant of the world in one sample.
//
// Replicas (realtime): the object's physics runs where the environment runs, so without one the object stands
// still. --standby starts replica R (--replica, 1 by default) as a hot standby: every period it takes the leading
// replica's object of that period as that one published it, computes the same contacts from the same robot states
// and advances the object as the leader does, publishing nothing. When the leader's object of a period has not come
// 0.3 periods after the standby's own measurement was due, the standby leads from that period on, under a term one
// higher: no period goes without a measurement, and the object moves on as it would have. A replica that hears a
// leader of a higher term (or of the same term and a lower replica number) follows it, and every reader of the
// environment takes the samples of the highest term it has seen only (wire::LeadFilter), so that a leader that was
// frozen and comes back is not listened to. A standby leads only once it has been in step for ten periods in a row,
// with the leader's object of the period or, from a leader late by up to a period, of the period before.
// Exit code: 0 when the coordinator ends the mission, 2 bad input, 3 a runtime error.
#include <algorithm>
#include <cmath>
#include <iostream>
#include <memory>
#include <optional>

#include "caging/model/obstacles.h"
#include "caging/plant/physics.h"
#include "replication/environment_replica.h"
#include "replication/saved_state.h"
#include "wire.h"

namespace {

using namespace caging;
using Clock = std::chrono::steady_clock;
using replication::EnvironmentReplica;

// How long a standby waits for the leader's object after its own measurement is due, in periods. The leader
// publishes within a fraction of a millisecond of the robots' states; past this the period's measurement would
// come too late for the robots' commands (they wait half a period), so the standby measures itself.
constexpr double kLeaderWaitPeriods = 0.3;
// A robot whose state has not come for this many periods is not waited for: it publishes on every boundary.
constexpr double kSilentRobotPeriods = 2.0;
// How far into the period the environment waits for a robot's late state before it measures with the one before.
// The coordinator waits for the measurement to the middle of the period and the robots for the command until then:
// measuring at the middle, as they give up, would leave every robot without its command, not only the late one.
constexpr double kGiveUpOnLateRobots = 0.4;

replication::ParticipantId Self(std::uint32_t replica) {
  return replication::ParticipantId::Member(replication::Role::kEnvironment, replica);
}

struct Options {
  wire::ServiceOptions service;
  wire::Mode mode = wire::Mode::kLockstep;
  std::string state_path;
  std::uint32_t replica = 1;
  bool standby = false;
};

class Environment {
 public:
  Environment(const Scene& scene, const Options& options)
      : scene_(scene),
        n_(scene.robots()),
        mode_(options.mode),
        replica_(options.replica),
        name_(Self(options.replica).Name()),
        model_(scene.robot),
        obstacles_(scene.obstacles, scene.obstacle_height_m),
        physics_(model_, obstacles_, scene.object, scene.contact),
        bus_(name_, options.service.bus),
        announce_(bus_, wire::kAnnounceTopic, "announce"),
        measurement_out_(bus_, wire::kEnvironmentTopic, wire::ControlProfile(mode_)),
        states_(bus_, wire::kRobotStateTopic, wire::ControlProfile(mode_)),
        mission_end_(bus_, wire::kMissionEndTopic, "announce"),
        announcements_(bus_, wire::kAnnounceTopic, "announce"),
        replicas_(mode_ == wire::Mode::kRealtime
                      ? std::make_unique<caging::dds::Reader<msg::TeamMeasurementPubSubType>>(
                            bus_, wire::kEnvironmentTopic, wire::ControlProfile(mode_))
                      : nullptr),
        faults_(bus_, name_),
        state_file_(options.state_path),
        stats_file_(options.service.stats_file),
        replication_(options.replica, options.standby, scene.dt_s, Clock::now()),
        team_(n_),
        contact_(Eigen::VectorXd::Zero(3 * n_)),
        have_(n_),
        states_used_(n_),
        heard_(n_),
        reported_(n_) {
    proximity_.Resize(n_, obstacles_.size());
    object_.position = scene.object_start;
    wire::Announce(announce_, Self(options.replica), scene.digest);
  }

  int Run() {
    if (!AwaitReaders()) return 3;
    if (!replication_.leading()) std::cerr << name_ << ": standing by as replica " << replica_ << "\n";
    // A restart: the object is where it was, at rest. While this process was down the world stood still for the
    // robots too (each worked out its contact with the object as last seen), and they braked to a stop: an
    // object resumed at its old speed would run into the robots ahead of it. A standby takes the leader's instead.
    const auto values = state_file_.Load(replication::SavedObject::kValues);
    if (const auto saved = values ? replication::SavedObject::FromValues(*values) : std::nullopt;
        saved && replication_.leading()) {
      object_.position = saved->position;
      std::cerr << name_ << ": resumed the object from the state file at (" << saved->position.x() << ", "
                << saved->position.y() << ")\n";
    }
    const int code = mode_ == wire::Mode::kLockstep ? RunLockstep() : RunRealtime();
    if (code != 0) return code;
    // The recorder may not have taken the last measurement in yet (it runs behind the mission's processes): once
    // this participant is gone, a reader drops what it has of it not yet taken, and the last period goes unrecorded
    // (test Lockstep.ABusyLoopOnTheRecordersCpuSlowsTheMissionButNoPeriodGoesUnrecorded). Asked to stop, nobody
    // waits for that period: a launcher that died has no recorder to acknowledge it.
    if (!wire::StopRequested()) measurement_out_.AwaitAcknowledged();
    WriteFigures();
    return 0;
  }

 private:
  // The measurements are read by the coordinator and the recorder, and in realtime by this process itself (its
  // replica reader). (The robots have what they need of them from the commands.)
  bool AwaitReaders() {
    const auto wait_start = Clock::now();
    wire::Participants participants;
    for (;;) {
      {
        std::lock_guard<std::mutex> lock(bus_.mutex());
        for (auto& q = announcements_.queue(); !q.empty(); q.pop_front()) participants.Add(q.front());
      }
      if (participants.SomeMatchedBy(measurement_out_, replication::Role::kCoordinator) &&
          participants.SomeMatchedBy(measurement_out_, replication::Role::kRecorder) &&
          (mode_ != wire::Mode::kRealtime || wire::MatchedHere(measurement_out_))) {
        return true;
      }
      if (wire::StopRequested() || Clock::now() - wait_start > wire::kStartTimeout) {
        std::cerr << name_ << ": the coordinator and the recorder did not appear\n";
        return false;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
  }

  // Under the bus's lock: takes robot states (for `wanted` in lockstep, counting down the robots still missing;
  // the newest in realtime), the other replicas' measurements, and the mission's end.
  void Drain(std::optional<std::uint64_t> wanted, int* missing) {
    for (auto& q = states_.queue(); !q.empty(); q.pop_front()) {
      const auto& s = q.front();
      ++received_;
      const int i = static_cast<int>(s.robot_id());
      if (i < 0 || i >= n_ || !wire::IsFinite(s) || (wanted && (s.tick() != *wanted || have_[i]))) continue;
      if (s.coordinator_term() > 0) followed_.Accept(wire::LeadOf(s));
      wire::FromMessage(s, &team_);
      states_used_[i] = s;
      heard_[i] = s.arrived;
      if (!have_[i] && missing) --*missing;
      have_[i] = true;
    }
    if (replicas_) {
      for (auto& q = replicas_->queue(); !q.empty(); q.pop_front()) HearReplica(q.front(), q.front().arrived);
    }
    for (auto& q = mission_end_.queue(); !q.empty(); q.pop_front()) {
      // A coordinator replaced while it was away may end the mission it no longer leads: not when the robots
      // follow one ahead of it. (One the robots have not reported following yet is not behind.)
      const wire::Lead ending = wire::LeadOf(q.front());
      const wire::Lead& followed = followed_.highest();
      if (wire::Ahead(followed, ending)) {
        std::cerr << name_ << ": ignored the end of the mission from coordinator " << ending.member << " (term "
                  << ending.term << "): the robots follow coordinator " << followed.member << " (term "
                  << followed.term << ")\n";
        continue;
      }
      if (!finished_) {
        finished_ = true;
        mission_cpu_.Stop();
        deadline_misses_ = states_.deadline_misses();  // what follows is the robots shutting down
      }
    }
  }

  // Another replica's measurement: a leader ahead of this one is followed; its newest is kept for its object.
  void HearReplica(const msg::TeamMeasurement& m, Clock::time_point arrived) {
    if (m.replica() == replica_ || wire::WhatIsWrong(m, n_, obstacles_.size()) != nullptr) return;
    const EnvironmentReplica::Heard heard = replication_.HearReplica(wire::LeadOf(m), arrived);
    if (heard == EnvironmentReplica::Heard::kSteppedBack) {
      std::cerr << name_ << ": replica " << m.replica() << " leads (term " << m.term() << "): following it\n";
    }
    if (heard != EnvironmentReplica::Heard::kIgnored) leader_measurement_ = m;
  }

  // Measures period `tick_` (publishing it when this replica leads) and advances the object over it.
  void MeasureAndAdvance(bool publish) {
    physics_.ComputeContacts(team_, object_, &contact_, &push_);
    if (publish) {
      obstacles_.QueryAll(team_, &proximity_);
      msg::TeamMeasurement measurement = wire::ToMessage(tick_, states_used_, object_, proximity_, contact_, replica_,
                                                          replication_.term());
      measurement_out_.Write(measurement);
      ++sent_;
    }
    physics_.AdvanceObject(scene_.dt_s, push_, &object_);
    ++periods_since_adopted_;
    replication::SavedObject{object_.position}.ToValues(&saved_object_);
    state_file_.Save(saved_object_);
    ++tick_;
    mission_cpu_.Start();  // the first measurement: the mission runs
  }

  int RunLockstep() {
    while (!finished_ && !wire::StopRequested()) {
      std::fill(have_.begin(), have_.end(), false);
      int missing = n_;
      const bool ready = bus_.WaitUntil(
          [&] {
            Drain(tick_, &missing);
            states_.WakeAfter(missing);  // woken once, when the states of every robot may be in
            return finished_ || missing == 0 || wire::StopRequested();
          },
          tick_ == 0 ? wire::kStartTimeout : wire::kStepTimeout);
      if (finished_ || wire::StopRequested()) break;
      if (!ready) {
        std::cerr << name_ << ": robot states for tick " << tick_ << " missing after 10 s\n";
        return 3;
      }
      MeasureAndAdvance(true);
    }
    return 0;
  }

  // Measure as soon as every robot has reported in the period, or 0.4 of the way through it with what is newest.
  int RunRealtime() {
    wire::Period period(scene_.dt_s);
    const auto leader_wait = std::chrono::nanoseconds(static_cast<long long>(kLeaderWaitPeriods * scene_.dt_s * 1e9));
    const auto silent = std::chrono::nanoseconds(static_cast<long long>(kSilentRobotPeriods * scene_.dt_s * 1e9));
    long reported_misses = 0;
    while (!finished_ && !wire::StopRequested()) {
      faults_.Poll();
      replication_.RoundStarted(Clock::now());
      bus_.WaitUntil(
          [&] {
            Drain(std::nullopt, nullptr);
            const int waited_for = LiveRobotsNotFresh(period.start(), silent);
            states_.WakeAfter(waited_for);  // woken once, when their states may all be in
            return finished_ || wire::StopRequested() || waited_for == 0;
          },
          period.NextAt(kGiveUpOnLateRobots) - Clock::now());
      if (finished_ || wire::StopRequested()) break;
      replication_.InputsTaken(Clock::now());
      // Until every robot has been heard from once there is no world to measure.
      if (std::all_of(have_.begin(), have_.end(), [](bool b) { return b; })) RunPeriod(leader_wait, period.start());
      if (tick_ == 1) misses_at_start_ = states_.deadline_misses();  // the first measurement: the mission runs
      if (states_.deadline_misses() != reported_misses) {
        reported_misses = states_.deadline_misses();
        std::cerr << name_ << ": a robot state missed its deadline near tick " << tick_ << " (" << reported_misses
                  << " so far)\n";
      }
      // Once per period: the next states come on the next boundary. What comes before it is late for this one.
      period.Wait();
    }
    return 0;
  }

  // How many robots have not reported in this period, but for those silent for longer than `silent` (killed,
  // frozen): waiting for them would hold the others' measurements to the middle of the period, past when those
  // robots stop waiting for them. A state is of the period when it came after the period's boundary: one of a
  // robot that was late for the period before, taken in after that period's measurement, is not this period's,
  // and measuring as soon as it is in would measure that robot a period behind from then on.
  int LiveRobotsNotFresh(Clock::time_point period_start, std::chrono::nanoseconds silent) const {
    const auto now = Clock::now();
    int not_fresh = 0;
    for (int i = 0; i < n_; ++i) not_fresh += heard_[i] < period_start && now - heard_[i] <= silent;
    return not_fresh;
  }

  // Brings the object to the start of the period `periods` after that of the leader's measurement `m`: on from
  // where it is if it was taken from `m` and is not past that period yet, else from `m`'s.
  void AdvanceFromLeader(const msg::TeamMeasurement& m, int periods) {
    if (!Taken(m) || periods_since_adopted_ > periods) {
      object_ = wire::ObjectOf(m);
      adopted_ = m;
      periods_since_adopted_ = 0;
    }
    for (; periods_since_adopted_ < periods; ++periods_since_adopted_) {
      physics_.ComputeContacts(team_, object_, &contact_, &push_);
      physics_.AdvanceObject(scene_.dt_s, push_, &object_);
    }
  }

  // Whether the object was taken from `m` (and advanced from there since).
  bool Taken(const msg::TeamMeasurement& m) const { return adopted_ && adopted_->stamp_ns() == m.stamp_ns(); }

  // Which robots' states came after `period_start`.
  const std::vector<bool>& ReportedSince(Clock::time_point period_start) {
    for (int i = 0; i < n_; ++i) reported_[i] = heard_[i] >= period_start;
    return reported_;
  }

  // One realtime period's measurement: the leader's own; a standby's from the leader's object of the period,
  // unless that does not come in time, and then it leads (EnvironmentReplica decides).
  void RunPeriod(std::chrono::nanoseconds leader_wait, Clock::time_point period_start) {
    if (replication_.leading()) {
      Carry(replication_.LeadPeriod());
      return;
    }
    const auto periods_before = [&] {
      return wire::PeriodsBefore(*leader_measurement_, states_used_, ReportedSince(period_start), scene_.dt_s);
    };
    const auto taken = [&] { return Taken(*leader_measurement_); };
    {
      std::lock_guard<std::mutex> lock(bus_.mutex());
      states_.WakeAfter(1);  // each state may tell which period the leader's measurement is of
    }
    const bool heard = bus_.WaitUntil(
        [&] {
          Drain(std::nullopt, nullptr);
          if (wire::StopRequested()) return true;
          if (!leader_measurement_) return false;
          const std::optional<int> before = periods_before();
          return before ? *before <= 0 : !taken();  // with no robot reported, a new one is this period's
        },
        leader_wait);
    EnvironmentReplica::StandbyInputs in;
    in.have_leader = leader_measurement_.has_value();
    in.leaders_of_period = heard && in.have_leader;
    if (in.have_leader) {
      in.taken = taken();
      const std::vector<bool>& reported = ReportedSince(period_start);
      in.hears_no_robot = std::none_of(reported.begin(), reported.end(), [](bool r) { return r; });
      if (!in.leaders_of_period) in.periods_before = periods_before().value_or(in.taken ? periods_since_adopted_ : 1);
    }
    const EnvironmentReplica::Decision d = replication_.StandbyPeriod(in, Clock::now());
    if (d.entered_cut_off) {
      std::cerr << name_ << ": neither the leader's object nor any robot's state came in tick " << tick_
                << ": cut off from them, not taking over\n";
    }
    if (d.action == EnvironmentReplica::Action::kTakeOver) {
      std::cerr << name_ << ": taking over at tick " << tick_ << " (term " << replication_.term()
                << "): the leader's object of this period did not come";
      if (d.leader_gone) {
        std::cerr << ", nor any of the leader's for " << std::lround(d.silent_periods) << " periods, and this replica "
                  << "was not in step; the object of its newest, of " << in.periods_before << " period(s) before, "
                  << "where it stood since\n";
      } else {
        std::cerr << "; the object from its newest, of " << in.periods_before << " period(s) before\n";
      }
    }
    Carry(d);
  }

  // Does what the replication decided for the period.
  void Carry(const EnvironmentReplica::Decision& d) {
    using Action = EnvironmentReplica::Action;
    switch (d.action) {
      case Action::kNothing: return;
      case Action::kMeasure: MeasureAndAdvance(true); return;
      case Action::kFollow:
        AdvanceFromLeader(*leader_measurement_, 0);
        MeasureAndAdvance(false);
        return;
      case Action::kCatchUp:
        AdvanceFromLeader(*leader_measurement_, d.periods);
        MeasureAndAdvance(false);
        return;
      case Action::kStartOver: AdvanceFromLeader(*leader_measurement_, d.periods); return;
      case Action::kTakeOver:
        AdvanceFromLeader(*leader_measurement_, d.periods);
        MeasureAndAdvance(true);
        return;
    }
  }

  void WriteFigures() const {
    const double misses = static_cast<double>((finished_ ? deadline_misses_ : states_.deadline_misses()) - misses_at_start_);
    wire::WriteFigures(stats_file_, {{"ticks", static_cast<double>(tick_)},
                                     {"samples_sent", static_cast<double>(sent_)},
                                     {"states_received", static_cast<double>(received_)},
                                     {"takeovers", static_cast<double>(replication_.takeovers())},
                                     // While the mission ran: from the first measurement to its end.
                                     {"deadline_misses", misses},
                                     {"deadline_misses_total", static_cast<double>(states_.deadline_misses())},
                                     {"mission_cpu_s", mission_cpu_.seconds()}});
  }

  Scene scene_;
  int n_;
  wire::Mode mode_;
  std::uint32_t replica_;
  std::string name_;
  RobotinoModel model_;
  ObstacleField obstacles_;
  PhysicsWorld physics_;
  caging::dds::Bus bus_;
  caging::dds::Writer<msg::AnnouncePubSubType> announce_;
  caging::dds::Writer<msg::TeamMeasurementPubSubType> measurement_out_;
  caging::dds::Reader<msg::RobotStatePubSubType> states_;
  caging::dds::Reader<msg::MissionEndPubSubType> mission_end_;
  caging::dds::Reader<msg::AnnouncePubSubType> announcements_;
  std::unique_ptr<caging::dds::Reader<msg::TeamMeasurementPubSubType>> replicas_;  // realtime: the other replicas
  wire::FaultHook faults_;
  wire::StateFile state_file_;
  std::string stats_file_;

  EnvironmentReplica replication_;
  std::optional<msg::TeamMeasurement> leader_measurement_;  // the leader's newest
  std::optional<msg::TeamMeasurement> adopted_;             // the last of them whose object was taken
  int periods_since_adopted_ = 0;                           // that the object was advanced over since

  TeamState team_;
  ObjectState object_;
  ProximityTable proximity_;
  Eigen::VectorXd contact_;
  Eigen::Vector2d push_ = Eigen::Vector2d::Zero();
  std::vector<double> saved_object_ = std::vector<double>(2);
  std::vector<bool> have_;  // heard from at all
  std::vector<msg::RobotState> states_used_;  // each robot's newest, in team_: the measurement carries them
  std::vector<Clock::time_point> heard_;   // when each robot's state last came
  std::vector<bool> reported_;             // whether in this period (ReportedSince)
  long received_ = 0, sent_ = 0, deadline_misses_ = 0, misses_at_start_ = 0;
  std::uint64_t tick_ = 0;
  bool finished_ = false;
  wire::LeadFilter followed_;  // of the coordinators the robots' states say they follow, the most advanced
  wire::MissionCpuTime mission_cpu_;  // from the first measurement to the end
};

}  // namespace

int main(int argc, char** argv) {
  wire::InstallStopSignals();
  Options options;
  Scene scene;
  try {
    std::vector<std::string> value_flags = wire::ServiceValueFlags();
    for (const char* f : {"--mode", "--state-file", "--replica"}) value_flags.push_back(f);
    const CommandLine flags(argc, argv, value_flags, {"--standby"});
    options.service = wire::ReadServiceOptions(flags);
    options.mode = wire::ParseMode(flags.Get("--mode", "lockstep"));
    options.state_path = flags.Get("--state-file", "");
    options.standby = flags.has("--standby");
    const std::uint64_t replica = flags.GetUint("--replica", 1);
    if (replica < 1 || replica > 9) throw UsageError("--replica must be in 1..9, got " + std::to_string(replica));
    options.replica = static_cast<std::uint32_t>(replica);
    if ((options.standby || options.replica != 1) && options.mode != wire::Mode::kRealtime) {
      throw UsageError("--standby and --replica need --mode realtime (a lockstep mission stops with any participant)");
    }
    scene = wire::LoadServiceScene(options.service.config);
    wire::EnterScheduling(options.mode, options.service, Self(options.replica).Name());
  } catch (const std::exception& e) {
    std::cerr << "caging-environment: " << e.what() << "\n";
    return 2;
  }
  try {
    return Environment(scene, options).Run();
  } catch (const std::exception& e) {
    std::cerr << "environment: " << e.what() << "\n";
    return 3;
  }
}
