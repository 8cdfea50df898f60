// caging-robot: one Robotino. It owns that robot's dynamics: it publishes its state, applies the wheel torques it
// is commanded (clipped per wheel) with the contact force the environment measured, and integrates.
//
//   caging-robot --id K --config FILE [--mode lockstep|realtime] [--coordinator-id C] [--domain D]
//                [--transport shm|udp] [--discovery-server IP:PORT] [--profiles FILE] [--stats FILE]
//
// A command for another tick, from an unexpected coordinator, or carrying a NaN or infinity is rejected, counted and
// never applied. Lockstep: period `tick` runs when the command and the measurement for `tick` are in. Realtime: a
// period every dt of wall-clock time with the newest command and measurement; a command older than five periods
// is not reused: the robot brakes to rest with zero torque until a fresh one comes, and counts those periods.
// Exit code: 0 when the coordinator ends the mission, 2 bad input, 3 a runtime error.
#include <unistd.h>

#include <iostream>

#include "caging/physics.h"
#include "wire.h"

namespace {

using namespace caging;


constexpr int kStalePeriods = 5;

struct Figures {
  long ticks = 0, sent = 0, received = 0, rejected = 0, stale_periods = 0;
  std::vector<double> latency_us;  // state stamp -> command applied (realtime)
};

class Robot {
 public:
  Robot(const Scene& scene, int id, std::uint32_t coordinator_id, wire::Mode mode, const caging::dds::BusOptions& bus_options)
      : scene_(scene),
        id_(id),
        name_("robot-" + std::to_string(id)),
        coordinator_id_(coordinator_id),
        model_(scene.robot),
        bus_(name_, bus_options),
        announce_(bus_, wire::kAnnounceTopic, "announce"),
        state_out_(bus_, wire::kRobotStateTopic, wire::ControlProfile(mode)),
        commands_(bus_, wire::kCommandTopic, wire::ControlProfile(mode)),
        environment_(bus_, wire::kEnvironmentTopic, wire::ControlProfile(mode)),
        status_(bus_, wire::kStatusTopic, "control"),
        announcements_(bus_, wire::kAnnounceTopic, "announce"),
        team_(scene.robots()) {
    team_.q.segment<3>(3 * id) = scene.robot_start[id];
    wire::Announce(announce_, name_, "robot", id, scene.digest);
  }

  // Waits for the environment, the coordinator and the recorder (reliable, volatile topics reach only matched
  // readers). Returns 2 if another process for this robot started earlier, 3 on timeout, 0 when ready.
  int AwaitPeers() {
    const std::uint64_t started = wire::ProcessStartUnixNs();
    const auto me = static_cast<int32_t>(getpid());
    const auto wait_start = std::chrono::steady_clock::now();
    while (state_out_.matched() < 3) {
      {
        std::lock_guard<std::mutex> lock(bus_.mutex());
        for (auto& q = announcements_.queue(); !q.empty(); q.pop_front()) {
          const msg::Announce& a = q.front();
          if (a.participant().to_string() != name_ || a.pid() == me) continue;
          if (a.started_unix_ns() < started || (a.started_unix_ns() == started && a.pid() < me)) {
            std::cerr << name_ << ": robot " << id_ << " is already running (pid " << a.pid() << "): refusing to start\n";
            return 2;
          }
        }
      }
      if (wire::StopRequested() || std::chrono::steady_clock::now() - wait_start > wire::kStartTimeout) {
        std::cerr << name_ << ": the environment, coordinator and recorder did not appear\n";
        return 3;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    return 0;
  }

  int RunLockstep() {
    for (std::uint64_t tick = 0;; ++tick) {
      Publish(tick);
      bool have_environment = false;
      std::optional<msg::RobotCommand> command;
      const bool ready = bus_.WaitUntil(
          [&] {
            Drain(tick, &command, &have_environment);
            return finished_ || (command && have_environment) || wire::StopRequested();
          },
          tick == 0 ? wire::kStartTimeout : wire::kStepTimeout);  // the coordinator starts when it sees everyone
      if (finished_ || wire::StopRequested()) return 0;
      if (!ready) {
        std::cerr << name_ << ": no command or measurement for tick " << tick << "\n";
        return 3;
      }
      Apply(*command);
    }
  }

  // Every period: publish the state, wait up to half a period for the command computed from it (the environment
  // and the coordinator react to arrivals), apply the newest command, integrate, sleep to the next period.
  int RunRealtime() {
    wire::Period period(scene_.dt_s);
    period.Wait();
    std::optional<msg::RobotCommand> command;
    long command_age = kStalePeriods + 1;
    const auto half_period = std::chrono::nanoseconds(static_cast<long long>(scene_.dt_s * 0.5e9));
    for (std::uint64_t tick = 0; !finished_ && !wire::StopRequested(); ++tick) {
      Publish(tick);
      std::optional<msg::RobotCommand> fresh;
      bool have_environment = false;
      bus_.WaitUntil(
          [&] {
            Drain(std::nullopt, &fresh, &have_environment);
            return finished_ || wire::StopRequested() || (fresh && fresh->state_stamp_ns() == state_stamp_ns_);
          },
          half_period);
      if (fresh) {
        if (!command) misses_at_start_ = commands_.deadline_misses() + environment_.deadline_misses();
        command = fresh;
        command_age = 0;
        figures_.latency_us.push_back((static_cast<double>(caging::dds::NowNs()) - static_cast<double>(fresh->state_stamp_ns())) * 1e-3);
      } else {
        ++command_age;
      }
      if (command && command_age <= kStalePeriods) {
        Apply(*command);
      } else {
        ++figures_.stale_periods;
        msg::RobotCommand brake;  // no fresh command: zero torque, never an old one reused
        brake.wheel_torques({0.0, 0.0, 0.0});
        Apply(brake);
      }
      period.Wait();
    }
    overruns_ = period.overruns();
    return 0;
  }

  void WriteFigures(const std::string& path, long deadline_misses) {
    auto [p50, p99] = wire::MedianAndP99(&figures_.latency_us);
    wire::WriteFigures(path, {{"ticks", static_cast<double>(figures_.ticks)},
                              {"samples_sent", static_cast<double>(figures_.sent)},
                              {"commands_received", static_cast<double>(figures_.received)},
                              {"commands_rejected", static_cast<double>(figures_.rejected)},
                              {"stale_command_periods", static_cast<double>(figures_.stale_periods)},
                              {"deadline_misses", static_cast<double>(deadline_misses)},
                              {"period_overruns", static_cast<double>(overruns_)},
                              {"latency_state_to_command_us_p50", p50},
                              {"latency_state_to_command_us_p99", p99}});
  }
  // DEADLINE misses while the mission ran, from the first command to the end (before, the others are starting;
  // after, they are stopping).
  long deadline_misses() const {
    return (finished_ ? misses_at_end_ : commands_.deadline_misses() + environment_.deadline_misses()) - misses_at_start_;
  }

 private:
  void Publish(std::uint64_t tick) {
    msg::RobotState out = wire::ToMessage(id_, tick, team_, applied_);
    state_stamp_ns_ = out.stamp_ns();
    state_out_.Write(out);
    ++figures_.sent;
  }

  // Under the bus's lock: takes this robot's commands (checked) and measurements, for `tick` in lockstep or the
  // newest in realtime, and notices the end of the mission.
  void Drain(std::optional<std::uint64_t> tick, std::optional<msg::RobotCommand>* command, bool* have_environment) {
    for (auto& q = commands_.queue(); !q.empty(); q.pop_front()) {
      const msg::RobotCommand& c = q.front();
      if (static_cast<int>(c.robot_id()) != id_) continue;
      ++figures_.received;
      const bool right_tick = tick ? c.tick() == *tick : !last_command_tick_ || c.tick() > *last_command_tick_;
      const char* reason = !wire::IsFinite(c)                    ? "not finite"
                           : c.coordinator_id() != coordinator_id_ ? "from an unexpected coordinator"
                           : !right_tick                           ? "for another tick"
                                                                   : nullptr;
      if (reason) {
        ++figures_.rejected;
        std::cerr << name_ << ": rejected a command for tick " << c.tick() << " from coordinator " << c.coordinator_id()
                  << ": " << reason << "\n";
        continue;
      }
      *command = c;
      last_command_tick_ = c.tick();
    }
    for (auto& q = environment_.queue(); !q.empty(); q.pop_front()) {
      const msg::RobotEnvironment& e = q.front();
      if (static_cast<int>(e.robot_id()) != id_ || (tick && e.tick() != *tick)) continue;
      contact_ = Eigen::Vector2d(e.contact_force()[0], e.contact_force()[1]);
      *have_environment = true;
    }
    for (auto& q = status_.queue(); !q.empty(); q.pop_front()) {
      if (q.front().finished() && !finished_) {
        finished_ = true;
        misses_at_end_ = commands_.deadline_misses() + environment_.deadline_misses();  // then the others stop
      }
    }
  }

  void Apply(const msg::RobotCommand& command) {
    const Eigen::Vector3d torques(command.wheel_torques()[0], command.wheel_torques()[1], command.wheel_torques()[2]);
    AdvanceRobot(model_, scene_.dt_s, scene_.contact.substeps, torques, contact_, team_.q.segment<3>(3 * id_),
                 team_.qdot.segment<3>(3 * id_));
    applied_ = model_.ClipWheelTorques(torques);
    ++figures_.ticks;
  }

  Scene scene_;
  int id_;
  std::string name_;
  std::uint32_t coordinator_id_;
  RobotinoModel model_;
  caging::dds::Bus bus_;
  caging::dds::Writer<msg::AnnouncePubSubType> announce_;
  caging::dds::Writer<msg::RobotStatePubSubType> state_out_;
  caging::dds::Reader<msg::RobotCommandPubSubType> commands_;
  caging::dds::Reader<msg::RobotEnvironmentPubSubType> environment_;
  caging::dds::Reader<msg::StepStatusPubSubType> status_;
  caging::dds::Reader<msg::AnnouncePubSubType> announcements_;
  TeamState team_;  // only this robot's entries are used
  Eigen::Vector3d applied_ = Eigen::Vector3d::Zero();
  Eigen::Vector2d contact_ = Eigen::Vector2d::Zero();
  std::optional<std::uint64_t> last_command_tick_;
  std::uint64_t state_stamp_ns_ = 0;
  bool finished_ = false;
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
  std::uint32_t coordinator_id = 1;  // the only coordinator whose commands are applied
  wire::Mode mode = wire::Mode::kLockstep;
  try {
    std::vector<std::string> value_flags = wire::ServiceValueFlags();
    for (const char* f : {"--id", "--coordinator-id", "--mode"}) value_flags.push_back(f);
    const CommandLine flags(argc, argv, value_flags, {});
    options = wire::ReadServiceOptions(flags);
    if (!flags.has("--id")) throw UsageError("--id is required");
    id = static_cast<int>(flags.GetUint("--id", 0));
    coordinator_id = static_cast<std::uint32_t>(flags.GetUint("--coordinator-id", 1));
    mode = wire::ParseMode(flags.Get("--mode", "lockstep"));
    scene = wire::LoadServiceScene(options.config);
    if (id >= scene.robots()) {
      throw UsageError("--id " + std::to_string(id) + ": the scene has robots 0.." + std::to_string(scene.robots() - 1));
    }
  } catch (const std::exception& e) {
    std::cerr << "caging-robot: " << e.what() << "\n";
    return 2;
  }
  try {
    Robot robot(scene, id, coordinator_id, mode, options.bus);
    if (const int refused = robot.AwaitPeers()) return refused;
    const int code = mode == wire::Mode::kLockstep ? robot.RunLockstep() : robot.RunRealtime();
    robot.WriteFigures(options.stats_file, robot.deadline_misses());
    return code;
  } catch (const std::exception& e) {
    std::cerr << "robot-" << id << ": " << e.what() << "\n";
    return 3;
  }
}
