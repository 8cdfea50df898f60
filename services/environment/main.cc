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

#include "nodes/environment_node.h"
#include "wire.h"

namespace {

using namespace caging;
using Clock = std::chrono::steady_clock;
using nodes::EnvironmentNode;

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

// The environment's process: its node on Fast DDS, and the loop that times it.
class EnvironmentProcess {
 public:
  EnvironmentProcess(const Scene& scene, const Options& options)
      : scene_(scene),
        mode_(options.mode),
        replica_(options.replica),
        name_(Self(options.replica).Name()),
        stats_file_(options.service.stats_file),
        bus_(name_, options.service.bus),
        announce_(bus_, wire::kAnnounceTopic, "announce"),
        transport_(bus_, mode_, caging::dds::DdsTransport::kMeasurements),
        states_(bus_, wire::kRobotStateTopic, caging::dds::ControlProfile(mode_)),
        mission_end_(bus_, wire::kMissionEndTopic, "announce"),
        announcements_(bus_, wire::kAnnounceTopic, "announce"),
        replicas_(mode_ == wire::Mode::kRealtime
                      ? std::make_unique<caging::dds::Reader<msg::TeamMeasurementPubSubType>>(
                            bus_, wire::kEnvironmentTopic, caging::dds::ControlProfile(mode_))
                      : nullptr),
        faults_(bus_, name_),
        node_(scene, options.mode, options.replica, options.standby, options.state_path, transport_, Clock::now()) {
    wire::Announce(announce_, Self(options.replica), scene.digest);
  }

  int Run() {
    if (!AwaitReaders()) return 3;
    if (!node_.leading()) std::cerr << name_ << ": standing by as replica " << replica_ << "\n";
    if (const std::optional<Eigen::Vector2d> resumed = node_.ResumeFromStateFile()) {
      std::cerr << name_ << ": resumed the object from the state file at (" << resumed->x() << ", " << resumed->y()
                << ")\n";
    }
    const int code = mode_ == wire::Mode::kLockstep ? RunLockstep() : RunRealtime();
    if (code != 0) return code;
    // The recorder may not have taken the last measurement in yet (it runs behind the mission's processes): once
    // this participant is gone, a reader drops what it has of it not yet taken, and the last period goes unrecorded
    // (test Lockstep.ABusyLoopOnTheRecordersCpuSlowsTheMissionButNoPeriodGoesUnrecorded). Asked to stop, nobody
    // waits for that period: a launcher that died has no recorder to acknowledge it.
    if (!wire::StopRequested()) transport_.measurement_writer().AwaitAcknowledged();
    WriteFigures();
    return 0;
  }

 private:
  // The measurements are read by the coordinator and the recorder, and in realtime by this process itself (its
  // replica reader). (The robots have what they need of them from the commands.)
  bool AwaitReaders() {
    const auto wait_start = Clock::now();
    wire::Participants participants;
    auto& measurement_out = transport_.measurement_writer();
    for (;;) {
      {
        std::lock_guard<std::mutex> lock(bus_.mutex());
        for (auto& q = announcements_.queue(); !q.empty(); q.pop_front()) participants.Add(q.front());
      }
      if (participants.SomeMatchedBy(measurement_out, replication::Role::kCoordinator) &&
          participants.SomeMatchedBy(measurement_out, replication::Role::kRecorder) &&
          (mode_ != wire::Mode::kRealtime || wire::MatchedHere(measurement_out))) {
        return true;
      }
      if (wire::StopRequested() || Clock::now() - wait_start > wire::kStartTimeout) {
        std::cerr << name_ << ": the coordinator and the recorder did not appear\n";
        return false;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
  }

  // Hands the node what comes (robot states, the other replicas' measurements, the mission's end), on this thread
  // and outside the bus's lock (it publishes as it takes a state in lockstep), until `done()` or the deadline.
  // `states_wanted()`: how many robot states the loop is to be woken for (waking a thread is the dearest part of a
  // delivery on a small host). False when the deadline passed first.
  template <class Done, class Wanted>
  bool Await(Done done, Clock::time_point deadline, Wanted states_wanted) {
    int wanted = states_wanted();  // how many states to wake for: as many as the node still waits for
    return caging::dds::AwaitNode(
        bus_,
        [&] {
          for (auto& q = states_.queue(); !q.empty(); q.pop_front()) states_in_.push_back(std::move(q.front()));
          if (replicas_) {
            for (auto& q = replicas_->queue(); !q.empty(); q.pop_front()) replicas_in_.push_back(std::move(q.front()));
          }
          for (auto& q = mission_end_.queue(); !q.empty(); q.pop_front()) ends_in_.push_back(std::move(q.front()));
          if (states_in_.empty()) states_.WakeAfter(wanted);
          return !states_in_.empty() || !replicas_in_.empty() || !ends_in_.empty();
        },
        [&] {
          for (const auto& s : states_in_) node_.Receive(s, s.arrived);
          for (const auto& m : replicas_in_) node_.Receive(m, m.arrived);
          for (const msg::MissionEnd& e : ends_in_) node_.Receive(e);
          states_in_.clear();
          replicas_in_.clear();
          ends_in_.clear();
          NoteProgress();
          wanted = states_wanted();
        },
        done, wire::StopRequested, deadline);
  }

  int RunLockstep() {
    while (!node_.finished() && !wire::StopRequested()) {
      const std::uint64_t tick = node_.tick();
      const auto deadline = Clock::now() + (tick == 0 ? wire::kStartTimeout : wire::kStepTimeout);
      // Woken once, when the states of every robot may be in.
      if (!Await([&] { return node_.finished() || node_.tick() != tick; }, deadline, [&] { return node_.missing(); })) {
        std::cerr << name_ << ": robot states for tick " << tick << " missing after 10 s\n";
        return 3;
      }
    }
    return 0;
  }

  // Measure as soon as every robot has reported in the period, or 0.4 of the way through it with what is newest.
  int RunRealtime() {
    wire::Period period(scene_.dt_s);
    const auto leader_wait =
        std::chrono::nanoseconds(static_cast<long long>(EnvironmentNode::kLeaderWaitPeriods * scene_.dt_s * 1e9));
    long reported_misses = 0;
    while (!node_.finished() && !wire::StopRequested()) {
      faults_.Poll();
      node_.RoundStarted(Clock::now());
      const auto not_fresh = [&] { return node_.LiveRobotsNotFresh(period.start(), Clock::now()); };
      Await([&] { return node_.finished() || not_fresh() == 0; }, period.NextAt(EnvironmentNode::kGiveUpOnLateRobots),
            not_fresh);
      if (node_.finished() || wire::StopRequested()) break;
      node_.InputsTaken(Clock::now());
      if (node_.HeardEveryRobot()) {
        if (node_.leading()) {
          node_.LeadPeriod();
        } else {
          // Each state may tell which period the leader's measurement is of.
          const bool heard = Await([&] { return node_.HasLeadersMeasurementOf(period.start()); },
                                   Clock::now() + leader_wait, [] { return 1; });
          node_.StandbyPeriod(heard, period.start(), Clock::now());
        }
      }
      NoteProgress();
      if (node_.tick() == 1 && !misses_at_start_) misses_at_start_ = states_.deadline_misses();
      if (states_.deadline_misses() != reported_misses) {
        reported_misses = states_.deadline_misses();
        std::cerr << name_ << ": a robot state missed its deadline near tick " << node_.tick() << " ("
                  << reported_misses << " so far)\n";
      }
      // Once per period: the next states come on the next boundary. What comes before it is late for this one.
      period.Wait();
    }
    return 0;
  }

  // The mission's CPU time runs from the first measurement; the DEADLINE misses counted end with the mission (what
  // follows is the robots shutting down).
  void NoteProgress() {
    if (node_.tick() > 0) mission_cpu_.Start();
    if (node_.finished() && !misses_at_end_) {
      misses_at_end_ = states_.deadline_misses();
      mission_cpu_.Stop();
    }
  }

  void WriteFigures() const {
    const long total = states_.deadline_misses();
    const double misses = static_cast<double>(misses_at_end_.value_or(total) - misses_at_start_.value_or(0));
    wire::WriteFigures(stats_file_, {{"ticks", static_cast<double>(node_.tick())},
                                     {"samples_sent", static_cast<double>(node_.figures().sent)},
                                     {"states_received", static_cast<double>(node_.figures().received)},
                                     {"takeovers", static_cast<double>(node_.takeovers())},
                                     // While the mission ran: from the first measurement to its end.
                                     {"deadline_misses", misses},
                                     {"deadline_misses_total", static_cast<double>(total)},
                                     {"mission_cpu_s", mission_cpu_.seconds()}});
  }

  const Scene scene_;
  const wire::Mode mode_;
  const std::uint32_t replica_;
  const std::string name_;
  const std::string stats_file_;
  caging::dds::Bus bus_;
  caging::dds::Writer<msg::AnnouncePubSubType> announce_;
  caging::dds::DdsTransport transport_;
  caging::dds::Reader<msg::RobotStatePubSubType> states_;
  caging::dds::Reader<msg::MissionEndPubSubType> mission_end_;
  caging::dds::Reader<msg::AnnouncePubSubType> announcements_;
  std::unique_ptr<caging::dds::Reader<msg::TeamMeasurementPubSubType>> replicas_;  // realtime: the other replicas
  wire::FaultHook faults_;
  EnvironmentNode node_;
  // Taken from the readers, for the node.
  std::vector<caging::dds::Reader<msg::RobotStatePubSubType>::Received> states_in_;
  std::vector<caging::dds::Reader<msg::TeamMeasurementPubSubType>::Received> replicas_in_;
  std::vector<msg::MissionEnd> ends_in_;
  std::optional<long> misses_at_start_, misses_at_end_;
  wire::MissionCpuTime mission_cpu_;  // from the first measurement to the end
};

}  // namespace

int main(int argc, char** argv) {
  wire::InstallStopSignals();
  Options options;
  Scene scene;
  try {
    const CommandLine flags(
        "caging-environment", "The world of a distributed mission: the obstacles, the object, the contacts.", argc,
        argv,
        wire::WithServiceFlags({{"--replica", "R", "this replica's number, 1..9 (default 1; realtime)"},
                                {"--standby", "", "a hot standby: takes over when the leading replica falls silent"},
                                {"--state-file", "PATH", "keeps the object's state across its processes"}}));
    if (flags.help_asked()) {
      std::cout << flags.help();
      return 0;
    }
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
    return EnvironmentProcess(scene, options).Run();
  } catch (const std::exception& e) {
    std::cerr << "environment: " << e.what() << "\n";
    return 3;
  }
}
