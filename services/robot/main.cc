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

#include "caging/model/obstacles.h"
#include "caging/plant/physics.h"
#include "replication/saved_state.h"
#include "wire.h"

namespace {

using namespace caging;

// Periods a robot goes on with its newest command when no fresh one came, before it brakes to a stop on its own (the
// coordinator gone): the stop then starts within four periods of the coordinator's last command, inside the five
// periods a loss must be noticed in. A standby's first command comes in the fourth (it takes over after three
// silent periods), in time.
constexpr int kStalePeriods = 3;

// This robot's part of a team command (msg::TeamCommand).
struct Command {
  std::uint64_t stamp_ns = 0;
  std::uint64_t state_stamp_ns = 0;        // of the state it answers
  std::uint64_t measurement_stamp_ns = 0;  // of the measurement of that state
  bool safe_stop = false;
  std::array<double, 3> wheel_torques{};
  Eigen::Vector2d contact_force = Eigen::Vector2d::Zero();  // measured from that state
};

struct Figures {
  long ticks = 0, sent = 0, received = 0, rejected = 0, stale_periods = 0, safe_stop_periods = 0;
  long coordinator_switches = 0;
  long own_contact_periods = 0;  // realtime periods run on a contact worked out here (no command of the state)
  std::vector<double> latency_us;  // state stamp -> command applied
  // The same, split into its three legs to show where the time goes: the state to the environment sending its
  // measurement of it, that to the coordinator sending the command, that to the command applied. Every stamp is
  // of this host's steady clock.
  std::vector<double> to_measurement_us, to_command_us, to_applied_us;
};

class Robot {
 public:
  Robot(const Scene& scene, int id, std::set<std::uint32_t> coordinators, wire::Mode mode,
        const caging::dds::BusOptions& bus_options, const std::string& state_file, int replaces)
      : scene_(scene),
        id_(id),
        mode_(mode),
        name_(replication::ParticipantId::Robot(id).Name()),
        coordinators_(std::move(coordinators)),
        replaces_(replaces),
        model_(scene.robot),
        obstacles_(scene.obstacles, scene.obstacle_height_m),
        physics_(model_, obstacles_, scene.object, scene.contact),
        bus_(name_, bus_options),
        announce_(bus_, wire::kAnnounceTopic, "announce"),
        state_out_(bus_, wire::kRobotStateTopic, wire::ControlProfile(mode)),
        commands_(bus_, wire::kCommandTopic, wire::ControlProfile(mode)),
        announcements_(bus_, wire::kAnnounceTopic, "announce"),
        faults_(bus_, name_),
        state_file_(state_file),
        team_(scene.robots()) {
    team_.q.segment<3>(3 * id) = scene.robot_start[id];
    // A restart: the robot is where the hardware is. Its drives stopped with the process that commanded them, so
    // it stands still there (the twist saved is that of the last period run). The object is wherever the mission
    // took it: unknown until a command reports it, not at its start.
    const auto values = state_file_.Load(replication::SavedRobot::kValues);
    if (const auto saved = values ? replication::SavedRobot::FromValues(*values) : std::nullopt) {
      team_.q.segment<3>(3 * id) = saved->pose;
      std::cerr << name_ << ": resumed from " << state_file << " at (" << saved->pose.x() << ", " << saved->pose.y()
                << "), at rest\n";
    } else {
      last_object_ = ObjectState{scene.object_start, Eigen::Vector2d::Zero()};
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
    while (!participants.SomeMatchedBy(state_out_, replication::Role::kEnvironment) ||
           (recorder_reads && !participants.SomeMatchedBy(state_out_, replication::Role::kRecorder)) ||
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

  int RunLockstep() {
    for (std::uint64_t tick = 0;; ++tick) {
      Publish(tick);
      std::optional<Command> command;
      const bool ready = bus_.WaitUntil(
          [&] {
            Drain(tick, &command);
            return finished_ || command || wire::StopRequested();
          },
          tick == 0 ? wire::kStartTimeout : wire::kStepTimeout);  // the coordinator starts when it sees everyone
      if (finished_ || wire::StopRequested()) return 0;
      if (!ready) {
        std::cerr << name_ << ": no command for tick " << tick << "\n";
        return 3;
      }
      RecordLatency(*command);
      mission_cpu_.Start();
      contact_ = command->contact_force;
      Apply(command->wheel_torques);
      command_age_ = 0;
    }
  }

  // Every period: publish the state, wait up to half a period for the command computed from it (the environment
  // and the coordinator react to arrivals), apply the newest valid command or hold a safe stop, integrate, sleep to
  // the next period.
  int RunRealtime() {
    wire::Period period(scene_.dt_s);
    period.Wait();
    std::optional<Command> command;
    const auto half_period = std::chrono::nanoseconds(static_cast<long long>(scene_.dt_s * 0.5e9));
    for (std::uint64_t tick = 0; !finished_ && !wire::StopRequested(); ++tick) {
      faults_.Poll();
      Publish(tick);
      std::optional<Command> fresh;
      // The command answering this state: it carries the contact measured from it. One computed from an older
      // state (the environment silent) is not waited for beyond the half period.
      auto answers_this_state = [&] { return fresh && fresh->state_stamp_ns == state_stamp_ns_; };
      bus_.WaitUntil(
          [&] {
            Drain(std::nullopt, &fresh);
            return finished_ || wire::StopRequested() || answers_this_state();
          },
          half_period);
      if (fresh) {
        if (!command) misses_at_start_ = commands_.deadline_misses();
        mission_cpu_.Start();
        command = fresh;
        command_age_ = 0;
        RecordLatency(*fresh);
      } else {
        ++command_age_;
      }
      if (answers_this_state()) {
        contact_ = fresh->contact_force;
      } else {
        // No contact measured from this state: the environment or the coordinator is silent or late. The robot
        // works out its contact with the object as last reported (it stays there while the environment, where its
        // physics runs, is down) itself. Neither an old force held (it would push the robot away for ever) nor
        // none (braking would carry the robot into the object). No object heard yet (a robot restarted
        // mid-mission): no contact, rather than one against the object's start, which a robot on the cage
        // overlaps by metres.
        contact_ = last_object_ ? physics_.ContactOnRobot(team_.position(id_), team_.velocity(id_), *last_object_)
                                : Eigen::Vector2d::Zero();
        ++figures_.own_contact_periods;
      }
      holding_ = !(command && command_age_ <= kStalePeriods && !command->safe_stop);
      if (!holding_) {
        Apply(command->wheel_torques);
      } else {
        // No valid command: brake to rest, never an old command reused.
        ++(command && command->safe_stop && command_age_ <= kStalePeriods ? figures_.safe_stop_periods
                                                                             : figures_.stale_periods);
        const Eigen::Vector3d twist = Rotation(team_.heading(id_)).transpose() * team_.qdot.segment<3>(3 * id_);
        const Eigen::Vector3d brake = model_.SafeStopWheelTorques(twist, kSafeStopTimeConstantS);
        Apply({brake.x(), brake.y(), brake.z()});
      }
      period.Wait();
    }
    overruns_ = period.overruns();
    return 0;
  }

  void WriteFigures(const std::string& path, long deadline_misses) {
    std::vector<std::pair<std::string, double>> figures = {
        {"ticks", static_cast<double>(figures_.ticks)},
        {"samples_sent", static_cast<double>(figures_.sent)},
        {"commands_received", static_cast<double>(figures_.received)},
        {"commands_rejected", static_cast<double>(figures_.rejected)},
        {"stale_command_periods", static_cast<double>(figures_.stale_periods)},
        {"safe_stop_periods", static_cast<double>(figures_.safe_stop_periods)},
        {"coordinator_switches", static_cast<double>(figures_.coordinator_switches)},
        {"own_contact_periods", static_cast<double>(figures_.own_contact_periods)},
        {"deadline_misses", static_cast<double>(deadline_misses)},
        {"period_overruns", static_cast<double>(overruns_)},
        {"mission_cpu_s", mission_cpu_.seconds()}};
    for (auto [name, values] : {std::pair{"state_to_command", &figures_.latency_us},
                                {"state_to_measurement", &figures_.to_measurement_us},
                                {"measurement_to_command", &figures_.to_command_us},
                                {"command_to_applied", &figures_.to_applied_us}}) {
      auto [p50, p99] = wire::MedianAndP99(values);
      figures.emplace_back(std::string("latency_") + name + "_us_p50", p50);
      figures.emplace_back(std::string("latency_") + name + "_us_p99", p99);
    }
    wire::WriteFigures(path, figures);
  }
  // DEADLINE misses while the mission ran, from the first command to the end (before, the others are starting;
  // after, they are stopping).
  long deadline_misses() const {
    return (finished_ ? misses_at_end_ : commands_.deadline_misses()) - misses_at_start_;
  }

 private:
  void Publish(std::uint64_t tick) {
    msg::RobotState out = wire::ToMessage(id_, tick, team_, applied_);
    out.holding(holding_);
    if (following_) {
      out.coordinator_id(following_->member);
      out.coordinator_term(following_->term);
    }
    state_stamp_ns_ = out.stamp_ns();
    published_tick_ = tick;
    state_out_.Write(out);
    ++figures_.sent;
  }

  // Under the bus's lock: takes this robot's part of the team's commands (checked), for `tick` in lockstep or the
  // newest in realtime, and notices the end of the mission.
  void Drain(std::optional<std::uint64_t> tick, std::optional<Command>* command) {
    for (auto& q = commands_.queue(); !q.empty(); q.pop_front()) {
      const msg::TeamCommand& c = q.front();
      ++figures_.received;
      const bool right_tick = tick ? c.tick() == *tick : !last_command_tick_ || c.tick() > *last_command_tick_;
      const bool known = coordinators_.count(c.coordinator_id()) > 0;
      // The coordinator of the highest term leads (wire::Lead): one of a higher term than the one followed took
      // over, and one of a lower term was replaced (it may not know yet: it was stalled, or cut off).
      const wire::Lead lead = wire::LeadOf(c);
      const bool takeover = following_ && wire::Ahead(lead, *following_);
      const bool replaced = following_ && wire::Ahead(*following_, lead);
      const char* wrong = wire::WhatIsWrong(c, scene_.robots());
      // The end of the mission, for whatever tick, from a known coordinator not replaced (the one followed, or one
      // that took over in the last periods).
      if (c.finished() && !wrong && known && !replaced) {
        if (!finished_) misses_at_end_ = commands_.deadline_misses();  // then the others stop
        mission_cpu_.Stop();
        finished_ = true;
        continue;
      }
      // A takeover's clock may be behind the replaced one's last command: its ticks count from there.
      const char* reason = wrong                     ? wrong
                           : !known                  ? "from an unexpected coordinator"
                           : replaced                ? "from a coordinator of an earlier term"
                           : !right_tick && !takeover ? "for another tick"
                                                     : nullptr;
      if (reason) {
        ++figures_.rejected;
        std::cerr << name_ << ": rejected a command for tick " << c.tick() << " from coordinator " << c.coordinator_id()
                  << ": " << reason << "\n";
        continue;
      }
      if (takeover) {
        ++figures_.coordinator_switches;
        std::cerr << name_ << ": following coordinator " << lead.member << " (term " << lead.term << ") from tick "
                  << c.tick() << ", after coordinator " << following_->member << " (term " << following_->term
                  << ")\n";
      }
      following_ = lead;
      *command = Command{c.stamp_ns(),
                         c.state_stamps_ns()[id_],
                         c.measurement_stamp_ns(),
                         c.safe_stop(),
                         {c.wheel_torques()[3 * id_], c.wheel_torques()[3 * id_ + 1], c.wheel_torques()[3 * id_ + 2]},
                         wire::ContactForceOn(c, id_)};
      last_object_ = wire::ObjectOf(c);
      last_command_tick_ = c.tick();
    }
  }

  // The latency of a command about to be applied, from the stamp of the state it answers, and its legs.
  void RecordLatency(const Command& command) {
    const double now_ns = static_cast<double>(caging::dds::NowNs());
    const double state_ns = static_cast<double>(command.state_stamp_ns);
    const double measurement_ns = static_cast<double>(command.measurement_stamp_ns);
    const double command_ns = static_cast<double>(command.stamp_ns);
    figures_.latency_us.push_back((now_ns - state_ns) * 1e-3);
    figures_.to_measurement_us.push_back((measurement_ns - state_ns) * 1e-3);
    figures_.to_command_us.push_back((command_ns - measurement_ns) * 1e-3);
    figures_.to_applied_us.push_back((now_ns - command_ns) * 1e-3);
  }

  void Apply(const std::array<double, 3>& wheel_torques) {
    const Eigen::Vector3d torques(wheel_torques[0], wheel_torques[1], wheel_torques[2]);
    AdvanceRobot(model_, scene_.dt_s, scene_.contact.substeps, torques, contact_, team_.q.segment<3>(3 * id_),
                 team_.qdot.segment<3>(3 * id_));
    applied_ = model_.ClipWheelTorques(torques);
    ++figures_.ticks;
    replication::SavedRobot{team_.q.segment<3>(3 * id_), team_.qdot.segment<3>(3 * id_), applied_}.ToValues(&saved_);
    state_file_.Save(saved_);
  }

  Scene scene_;
  int id_;
  wire::Mode mode_;
  std::string name_;
  std::set<std::uint32_t> coordinators_;  // whose commands are valid
  int replaces_;                          // pid of the dead process this one replaces, or -1
  RobotinoModel model_;
  ObstacleField obstacles_;
  PhysicsWorld physics_;  // only for the contacts it works out alone
  caging::dds::Bus bus_;
  caging::dds::Writer<msg::AnnouncePubSubType> announce_;
  caging::dds::Writer<msg::RobotStatePubSubType> state_out_;
  caging::dds::Reader<msg::TeamCommandPubSubType> commands_;
  caging::dds::Reader<msg::AnnouncePubSubType> announcements_;
  wire::FaultHook faults_;
  wire::StateFile state_file_;
  std::vector<double> saved_;
  TeamState team_;  // only this robot's entries are used
  Eigen::Vector3d applied_ = Eigen::Vector3d::Zero();
  Eigen::Vector2d contact_ = Eigen::Vector2d::Zero();
  std::optional<ObjectState> last_object_;  // as the newest command reported it
  std::optional<std::uint64_t> last_command_tick_;
  std::optional<wire::Lead> following_;      // the coordinator whose commands are applied
  long command_age_ = kStalePeriods + 1;    // periods since the last valid command
  std::uint64_t state_stamp_ns_ = 0;
  std::uint64_t published_tick_ = 0;  // of the state last published
  bool finished_ = false;
  wire::MissionCpuTime mission_cpu_;  // from the first command to the end
  bool holding_ = false;  // the period just run was a safe stop
  long misses_at_end_ = 0;
  long misses_at_start_ = 0;
  long overruns_ = 0;
  Figures figures_;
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
    std::vector<std::string> value_flags = wire::ServiceValueFlags();
    for (const char* f : {"--id", "--coordinator-id", "--mode", "--state-file", "--replaces"}) value_flags.push_back(f);
    const CommandLine flags(argc, argv, value_flags, {});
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
    Robot robot(scene, id, coordinators, mode, options.bus, state_file, replaces);
    if (const int refused = robot.AwaitPeers()) return refused;
    const int code = mode == wire::Mode::kLockstep ? robot.RunLockstep() : robot.RunRealtime();
    robot.WriteFigures(options.stats_file, robot.deadline_misses());
    return code;
  } catch (const std::exception& e) {
    std::cerr << replication::ParticipantId::Robot(id).Name() << ": " << e.what() << "\n";
    return 3;
  }
}
