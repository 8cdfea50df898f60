// caging-robot: one Robotino. It owns that robot's dynamics: it publishes its state, applies the wheel torques it
// is commanded (clipped per wheel) with the contact force the environment measured (passed on with the command
// computed from that measurement), and integrates.
//
//   caging-robot --id K --config FILE [--mode lockstep|realtime] [--coordinator-id C[,C2...]] [--state-file PATH]
//                [--replaces PID] [--domain D] [--transport shm|udp] [--discovery-server IP:PORT] [--profiles FILE]
//                [--stats FILE]
//
// A command for another tick, from a coordinator not in --coordinator-id, or carrying a NaN or infinity is
// rejected, counted and never applied. Of several coordinators (a hot standby) the robot follows the one of the
// highest leadership term it has heard (wire::Lead): a standby that took over, from its first command on, and
// never again one it replaced, so it never applies commands of two in turn. Lockstep: period `tick` runs when the
// command for `tick` is in. Realtime: a period every dt of wall-clock time with the newest command; with no valid
// command for three periods, or told to by the coordinator (a participant missing), the robot holds a safe stop
// (it brakes itself to rest), and counts those periods. When no command answering the state just published came
// (the environment or the coordinator silent, or late), it works out its contact with the object as last reported
// itself.
//
// --state-file keeps the robot's physical state across processes: a robot restarted after a crash resumes from
// it (the hardware does not move back to the scene's start); --replaces PID is the dead process it replaces.
// Exit code: 0 when the coordinator ends the mission, 2 bad input, 3 a runtime error.
#include <unistd.h>

#include <array>
#include <iostream>
#include <memory>
#include <optional>
#include <set>

#include "nodes/robot_node.h"
#include "wire.h"

namespace {

using namespace caging;
using nodes::RobotNode;

// The robot's process: its node on Fast DDS, and the loop that times it.
class RobotProcess {
 public:
  RobotProcess(const Scene& scene, int id, std::set<std::uint32_t> coordinators, wire::Mode mode,
               const caging::dds::BusOptions& bus_options, const std::string& state_file, int replaces)
      : scene_(scene),
        id_(id),
        mode_(mode),
        name_(replication::ParticipantId::Robot(id).Name()),
        replaces_(replaces),
        bus_(name_, bus_options),
        announce_(bus_, wire::kAnnounceTopic, "announce"),
        transport_(bus_, mode, caging::dds::DdsTransport::kRobotStates),
        commands_(bus_, wire::kCommandTopic, caging::dds::ControlProfile(mode)),
        announcements_(bus_, wire::kAnnounceTopic, "announce"),
        faults_(bus_, name_),
        node_(scene, id, std::move(coordinators), mode, state_file, transport_) {
    if (const auto& pose = node_.resumed_pose()) {
      std::cerr << name_ << ": resumed from " << state_file << " at (" << pose->x() << ", " << pose->y()
                << "), at rest\n";
    }
    wire::Announce(announce_, replication::ParticipantId::Robot(id), scene.digest);
  }

  // Waits for the readers of its states, the environment's and the recorder's (reliable, volatile topics reach only
  // matched readers; by participant, as a monitor's reader counts as well), and for a coordinator's commands: in
  // realtime the periods before those come would be held for nothing. Returns 2 if another process for this robot
  // started earlier, 3 on timeout, 0 when ready.
  int AwaitPeers() {
    const std::uint64_t started = wire::ProcessStartUnixNs();
    const auto me = static_cast<int32_t>(getpid());
    const auto wait_start = std::chrono::steady_clock::now();
    wire::Participants participants;
    // (In lockstep the recorder reads the states in the measurements.)
    const bool recorder_reads = mode_ == wire::Mode::kRealtime;
    auto& state_out = transport_.state_writer();
    while (!participants.SomeMatchedBy(state_out, replication::Role::kEnvironment) ||
           (recorder_reads && !participants.SomeMatchedBy(state_out, replication::Role::kRecorder)) ||
           commands_.matched() < 1) {
      {
        std::lock_guard<std::mutex> lock(bus_.mutex());
        for (auto& q = announcements_.queue(); !q.empty(); q.pop_front()) {
          const msg::Announce& a = q.front();
          participants.Add(a);
          if (a.participant().to_string() != name_ || a.pid() == me || a.pid() == replaces_) continue;
          if (a.started_unix_ns() < started || (a.started_unix_ns() == started && a.pid() < me)) {
            std::cerr << name_ << ": robot " << id_ << " is already running (pid " << a.pid() << "): refusing to start\n";
            return 2;
          }
        }
      }
      if (wire::StopRequested() || std::chrono::steady_clock::now() - wait_start > wire::kStartTimeout) {
        std::cerr << name_ << ": the environment, the coordinator and the recorder did not appear\n";
        return 3;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    return 0;
  }

  // A period runs when its command is in: the node applies it and publishes the next state as it takes it.
  int RunLockstep() {
    node_.PublishState(0);
    while (!node_.finished() && !wire::StopRequested()) {
      const std::uint64_t tick = node_.published_tick();
      const auto timeout = tick == 0 ? wire::kStartTimeout : wire::kStepTimeout;  // the coordinator starts when
      const auto deadline = std::chrono::steady_clock::now() + timeout;           // it sees everyone
      if (!AwaitCommands([&] { return node_.finished() || node_.published_tick() != tick; }, deadline)) {
        std::cerr << name_ << ": no command for tick " << tick << "\n";
        return 3;
      }
      NoteProgress();
    }
    return 0;
  }

  // Every period: publish the state, wait up to half a period for the command computed from it (the environment
  // and the coordinator react to arrivals), apply the newest valid command or hold a safe stop, integrate, sleep to
  // the next period.
  int RunRealtime() {
    wire::Period period(scene_.dt_s);
    period.Wait();
    const auto half_period = std::chrono::nanoseconds(static_cast<long long>(scene_.dt_s * 0.5e9));
    for (std::uint64_t tick = 0; !node_.finished() && !wire::StopRequested(); ++tick) {
      faults_.Poll();
      node_.PublishState(tick);
      // The command answering this state: it carries the contact measured from it. One computed from an older
      // state (the environment silent) is not waited for beyond the half period.
      AwaitCommands([&] { return node_.finished() || node_.answered(); }, std::chrono::steady_clock::now() + half_period);
      const bool commanded_before = node_.commanded();
      node_.RunPeriod();
      if (!commanded_before && node_.commanded()) misses_at_start_ = commands_.deadline_misses();
      NoteProgress();
      period.Wait();
    }
    overruns_ = period.overruns();
    return 0;
  }

  void WriteFigures(const std::string& path) {
    RobotNode::Figures& f = node_.figures();
    std::vector<std::pair<std::string, double>> figures = {
        {"ticks", static_cast<double>(f.ticks)},
        {"samples_sent", static_cast<double>(f.sent)},
        {"commands_received", static_cast<double>(f.received)},
        {"commands_rejected", static_cast<double>(f.rejected)},
        {"stale_command_periods", static_cast<double>(f.stale_periods)},
        {"safe_stop_periods", static_cast<double>(f.safe_stop_periods)},
        {"coordinator_switches", static_cast<double>(f.coordinator_switches)},
        {"own_contact_periods", static_cast<double>(f.own_contact_periods)},
        {"deadline_misses", static_cast<double>(deadline_misses())},
        {"period_overruns", static_cast<double>(overruns_)},
        {"mission_cpu_s", mission_cpu_.seconds()}};
    for (auto [name, values] : {std::pair{"state_to_command", &f.latency_us},
                                {"state_to_measurement", &f.to_measurement_us},
                                {"measurement_to_command", &f.to_command_us},
                                {"command_to_applied", &f.to_applied_us}}) {
      auto [p50, p99] = wire::MedianAndP99(values);
      figures.emplace_back(std::string("latency_") + name + "_us_p50", p50);
      figures.emplace_back(std::string("latency_") + name + "_us_p99", p99);
    }
    wire::WriteFigures(path, figures);
  }

 private:
  // Hands the node every command that comes, on this thread and outside the bus's lock (the node publishes as it
  // takes one), until `done()` or the deadline. False when the deadline passed first.
  template <class Done>
  bool AwaitCommands(Done done, std::chrono::steady_clock::time_point deadline) {
    return caging::dds::AwaitNode(
        bus_,
        [&] {
          for (auto& q = commands_.queue(); !q.empty(); q.pop_front()) inbox_.push_back(std::move(q.front()));
          return !inbox_.empty();
        },
        [&] {
          for (const msg::TeamCommand& c : inbox_) node_.Receive(c);
          inbox_.clear();
        },
        done, wire::StopRequested, deadline);
  }

  // The mission's CPU time runs from the first command applied; the DEADLINE misses counted end with the mission
  // (after it, the others are stopping).
  void NoteProgress() {
    if (node_.commanded()) mission_cpu_.Start();
    if (node_.finished() && !misses_at_end_) {
      misses_at_end_ = commands_.deadline_misses();
      mission_cpu_.Stop();
    }
  }
  long deadline_misses() const { return misses_at_end_.value_or(commands_.deadline_misses()) - misses_at_start_; }

  const Scene scene_;
  const int id_;
  const wire::Mode mode_;
  const std::string name_;
  const int replaces_;  // pid of the dead process this one replaces, or -1
  caging::dds::Bus bus_;
  caging::dds::Writer<msg::AnnouncePubSubType> announce_;
  caging::dds::DdsTransport transport_;
  caging::dds::Reader<msg::TeamCommandPubSubType> commands_;
  caging::dds::Reader<msg::AnnouncePubSubType> announcements_;
  wire::FaultHook faults_;
  RobotNode node_;
  std::vector<msg::TeamCommand> inbox_;  // taken from the reader, for the node
  wire::MissionCpuTime mission_cpu_;     // from the first command to the end
  std::optional<long> misses_at_end_;
  long misses_at_start_ = 0;
  long overruns_ = 0;
};

}  // namespace

int main(int argc, char** argv) {
  wire::InstallStopSignals();
  wire::ProcessStartUnixNs();  // fixes this process's start time now
  wire::ServiceOptions options;
  Scene scene;
  int id = -1;
  std::set<std::uint32_t> coordinators;  // the coordinators whose commands are applied
  wire::Mode mode = wire::Mode::kLockstep;
  std::string state_file;
  int replaces = -1;
  try {
    const CommandLine flags(
        "caging-robot", "One Robotino of a distributed mission.", argc, argv,
        wire::WithServiceFlags({{"--id", "K", "which robot of the scene (required)"},
                                {"--coordinator-id", "C[,C2...]", "the coordinators whose commands it applies "
                                                                   "(default 1)"},
                                {"--state-file", "PATH", "keeps the robot's state across its processes"},
                                {"--replaces", "PID", "the dead process this one replaces"}}));
    if (flags.help_asked()) {
      std::cout << flags.help();
      return 0;
    }
    options = wire::ReadServiceOptions(flags);
    if (!flags.has("--id")) throw UsageError("--id is required");
    id = static_cast<int>(flags.GetUint("--id", 0));
    coordinators = wire::ParseIdList("--coordinator-id", flags.Get("--coordinator-id", "1"));
    state_file = flags.Get("--state-file", "");
    replaces = flags.has("--replaces") ? static_cast<int>(flags.GetUint("--replaces", 0)) : -1;
    mode = wire::ParseMode(flags.Get("--mode", "lockstep"));
    scene = wire::LoadServiceScene(options.config);
    if (id >= scene.robots()) {
      throw UsageError("--id " + std::to_string(id) + ": the scene has robots 0.." + std::to_string(scene.robots() - 1));
    }
    wire::EnterScheduling(mode, options, replication::ParticipantId::Robot(id).Name());
  } catch (const std::exception& e) {
    std::cerr << "caging-robot: " << e.what() << "\n";
    return 2;
  }
  try {
    RobotProcess robot(scene, id, coordinators, mode, options.bus, state_file, replaces);
    if (const int refused = robot.AwaitPeers()) return refused;
    const int code = mode == wire::Mode::kLockstep ? robot.RunLockstep() : robot.RunRealtime();
    robot.WriteFigures(options.stats_file);
    return code;
  } catch (const std::exception& e) {
    std::cerr << replication::ParticipantId::Robot(id).Name() << ": " << e.what() << "\n";
    return 3;
  }
}
