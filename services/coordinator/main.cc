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

#include "nodes/coordinator_node.h"
#include "wire.h"

namespace {

using namespace caging;
using Clock = std::chrono::steady_clock;
using nodes::CoordinatorNode;

replication::ParticipantId Self(std::uint32_t id) {
  return replication::ParticipantId::Member(replication::Role::kCoordinator, id);
}

struct Options {
  wire::ServiceOptions service;
  CoordinatorNode::Options node;
};

// The coordinator's process: its node on Fast DDS, and the loop that times it.
class CoordinatorProcess {
 public:
  CoordinatorProcess(const Scene& scene, const Options& options)
      : scene_(scene),
        options_(options),
        n_(scene.robots()),
        name_(Self(options.node.id).Name()),
        bus_(name_, options.service.bus),
        announce_(bus_, wire::kAnnounceTopic, "announce"),
        transport_(bus_, options.node.mode,
                   caging::dds::DdsTransport::kCommands | caging::dds::DdsTransport::kStatuses |
                       caging::dds::DdsTransport::kMissionEnds),
        measurements_(bus_, wire::kEnvironmentTopic, caging::dds::ControlProfile(options.node.mode)),
        status_in_(options.node.mode == wire::Mode::kRealtime
                       ? std::make_unique<caging::dds::Reader<msg::StepStatusPubSubType>>(bus_, wire::kStatusTopic,
                                                                                          "watch")
                       : nullptr),
        announcements_(bus_, wire::kAnnounceTopic, "announce"),
        faults_(bus_, name_),
        node_(scene, options.node, transport_, Clock::now()) {
    // Other coordinators' statuses (and this one's own, which the reader gets too) are taken in when a
    // measurement wakes the loop: their arrival stamps say when they came, and waking for them would cost every
    // period a wake-up.
    if (status_in_) {
      std::lock_guard<std::mutex> lock(bus_.mutex());
      status_in_->WakeAfter(0);
    }
    wire::Announce(announce_, Self(options.node.id), scene.digest);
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
          participants_.SomeMatchedBy(transport_.mission_end_writer(), replication::Role::kEnvironment) &&
          participants_.SomeMatchedBy(transport_.status_writer(), replication::Role::kRecorder) &&
          (!status_in_ || wire::MatchedHere(transport_.status_writer()));
      const bool commands_read = participants_.EveryRobotMatchedBy(transport_.command_writer(), n_);
      if (announced && commands_read && end_and_status_read) {
        std::cerr << name_ << ": all " << n_ + 2 << " participants matched after "
                  << std::chrono::duration<double>(Clock::now() - wait_start).count() << " s\n";
        return 0;
      }
      if (wire::StopRequested() || Clock::now() - wait_start > wire::kStartTimeout) {
        std::cerr << name_ << ": the robots, environment and recorder did not appear (commands "
                  << (commands_read ? "matched by every robot" : "not matched by every robot")
                  << ", mission end and status " << (end_and_status_read ? "matched" : "not matched")
                  << " by the environment, the recorder and this process, " << digests.size()
                  << " participants announced)\n";
        return 3;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
  }

  // The node controls a period as its measurement comes.
  int RunLockstep() {
    while (node_.progress() == CoordinatorNode::Progress::kRunning) {
      const std::uint64_t tick = node_.tick();
      const auto deadline = Clock::now() + (tick == 0 ? wire::kStartTimeout : wire::kStepTimeout);
      if (!Await([&] { return node_.progress() != CoordinatorNode::Progress::kRunning || node_.tick() != tick; },
                 deadline)) {
        std::cerr << name_ << ": the measurement of tick " << tick << " missing after 10 s\n";
        return 3;
      }
      // Interrupted, unless the mission ended first (the launcher stops everyone once it has recorded the end).
      if (wire::StopRequested() && node_.progress() == CoordinatorNode::Progress::kRunning) return 3;
    }
    return ExitCode();
  }

  // Control as soon as a measurement that came in the period is in, or at the middle of the period with the newest.
  int RunRealtime() {
    node_.ResumeFromStateFile();
    wire::Period period(scene_.dt_s);
    for (;;) {
      std::vector<msg::FaultCommand> measurement_faults;
      faults_.Poll(&measurement_faults);
      node_.InjectFaults(measurement_faults);
      Await([&] { return node_.HasMeasurementSince(period.start()); }, period.NextAt(0.5));
      if (wire::StopRequested()) return node_.following() ? 0 : 3;  // a standby is stopped with the mission
      NoteStart();
      if (node_.RunPeriod(period.start(), Clock::now()) != CoordinatorNode::Progress::kRunning) return ExitCode();
      NoteProgress();
      // Once per period: the mission's clock is the control periods.
      period.Wait();
    }
  }

  void WriteFigures() {
    const CoordinatorNode::Figures& f = node_.figures();
    wire::WriteFigures(options_.service.stats_file,
                       {{"ticks", static_cast<double>(node_.tick())},
                        {"samples_sent", static_cast<double>(f.sent)},
                        {"samples_received", static_cast<double>(f.received)},
                        {"measurements_rejected", static_cast<double>(f.rejected_measurements)},
                        {"held_periods", static_cast<double>(f.held_periods)},
                        {"takeovers", static_cast<double>(node_.takeovers())},
                        {"late_robot_periods", static_cast<double>(f.late_periods)},
                        // Realtime: periods controlled, at the middle of the period, with the newest measurement
                        // rather than one of this period; and periods whose measurement had a robot's state of the
                        // period before (the environment went on without it).
                        {"stale_measurement_periods", static_cast<double>(f.stale_measurement_periods)},
                        {"stale_state_periods", static_cast<double>(f.stale_state_periods)},
                        {"deadline_misses", static_cast<double>(misses_until_last_period_ - misses_at_start_)},
                        // From this process's first period of control to the end: the mission without start-up
                        // and shut-down (the launcher's wall_time_s has both).
                        {"mission_wall_time_s", mission_wall_s_},
                        {"mission_cpu_s", mission_cpu_.seconds()},
                        {"deadline_misses_total", static_cast<double>(measurements_.deadline_misses())}});
  }

 private:
  // Hands the node what comes (measurements; in realtime other coordinators' statuses, taken when a measurement
  // wakes the loop), on this thread and outside the bus's lock (the node publishes as it takes a measurement in
  // lockstep), until `done()` or the deadline. False when the deadline passed first.
  template <class Done>
  bool Await(Done done, Clock::time_point deadline) {
    return caging::dds::AwaitNode(
        bus_,
        [&] {
          for (auto& q = measurements_.queue(); !q.empty(); q.pop_front()) {
            measurements_in_.push_back(std::move(q.front()));
          }
          if (status_in_) {
            for (auto& q = status_in_->queue(); !q.empty(); q.pop_front()) statuses_in_.push_back(std::move(q.front()));
          }
          return !measurements_in_.empty();
        },
        [&] {
          NoteStart();
          for (const auto& m : measurements_in_) node_.Receive(m, m.arrived);
          for (const auto& s : statuses_in_) node_.Receive(s, s.arrived);
          measurements_in_.clear();
          statuses_in_.clear();
          NoteProgress();
        },
        done, wire::StopRequested, deadline);
  }

  // Before a period may run: the DEADLINE misses counted from the first period of control on.
  void NoteStart() {
    if (node_.tick() == 0) misses_at_start_ = measurements_.deadline_misses();
  }
  // After: the mission's wall and CPU time run from this process's first period of control (a standby's, at its
  // takeover) to the end; the misses while the mission ran end with its last period (then the others stop).
  void NoteProgress() {
    const auto now = Clock::now();
    if (node_.figures().sent > 0 && !first_period_) first_period_ = now;
    if (first_period_) mission_cpu_.Start();
    if (node_.progress() == CoordinatorNode::Progress::kRunning) {
      misses_until_last_period_ = measurements_.deadline_misses();
    } else if (first_period_ && mission_wall_s_ == 0) {
      mission_wall_s_ = std::chrono::duration<double>(now - *first_period_).count();
      mission_cpu_.Stop();
    }
  }

  int ExitCode() {
    NoteProgress();
    return node_.progress() == CoordinatorNode::Progress::kNumericalFault ? 3 : 0;
  }

  const Scene& scene_;
  const Options options_;
  const int n_;
  const std::string name_;
  caging::dds::Bus bus_;
  caging::dds::Writer<msg::AnnouncePubSubType> announce_;
  caging::dds::DdsTransport transport_;
  caging::dds::Reader<msg::TeamMeasurementPubSubType> measurements_;
  // Realtime only: other coordinators' statuses (a standby follows the leader by them; a leader steps back for
  // one under a higher term). A lockstep mission has one coordinator, and delivering its status to itself cost
  // every tick a write and a wake-up on the first CPU.
  std::unique_ptr<caging::dds::Reader<msg::StepStatusPubSubType>> status_in_;
  caging::dds::Reader<msg::AnnouncePubSubType> announcements_;
  wire::Participants participants_;  // announced: whose readers the commands and the status wait for
  wire::FaultHook faults_;
  CoordinatorNode node_;
  // Taken from the readers, for the node.
  std::vector<caging::dds::Reader<msg::TeamMeasurementPubSubType>::Received> measurements_in_;
  std::vector<caging::dds::Reader<msg::StepStatusPubSubType>::Received> statuses_in_;
  long misses_at_start_ = 0, misses_until_last_period_ = 0;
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
    const CommandLine flags(
        "caging-coordinator", "The decision agent and the task hierarchy of a distributed mission.", argc, argv,
        wire::WithServiceFlags({{"--agent", "NAME", "the decision agent: " + AgentNames() + " (default dtmc)"},
                                {"--seed", "N", "the agent's seed (default: the scene's)"},
                                {"--id", "ID", "this coordinator's id (default 1)"},
                                {"--standby", "", "a hot standby: takes over when the leader falls silent"},
                                {"--state-file", "PATH", "keeps the mission's state across its processes"}}));
    if (flags.help_asked()) {
      std::cout << flags.help();
      return 0;
    }
    options.service = wire::ReadServiceOptions(flags);
    scene = wire::LoadServiceScene(options.service.config);
    CoordinatorNode::Options& node = options.node;
    node.agent = flags.GetAgent("--agent", AgentKind::kDtmc);
    node.seed = flags.GetUint("--seed", scene.agent.default_seed);
    node.id = static_cast<std::uint32_t>(flags.GetUint("--id", 1));
    node.mode = wire::ParseMode(flags.Get("--mode", "lockstep"));
    node.standby = flags.has("--standby");
    node.state_file = flags.Get("--state-file", "");
    if (node.standby && node.mode != wire::Mode::kRealtime) {
      throw UsageError("--standby needs --mode realtime (a lockstep mission stops with any participant)");
    }
    wire::EnterScheduling(node.mode, options.service, Self(node.id).Name());
  } catch (const std::exception& e) {
    std::cerr << "caging-coordinator: " << e.what() << "\n";
    return 2;
  }
  try {
    CoordinatorProcess coordinator(scene, options);
    if (const int code = coordinator.AwaitParticipants()) return code;
    const int code =
        options.node.mode == wire::Mode::kLockstep ? coordinator.RunLockstep() : coordinator.RunRealtime();
    coordinator.WriteFigures();
    return code;
  } catch (const std::exception& e) {
    std::cerr << "coordinator: " << e.what() << "\n";
    return 3;
  }
}
