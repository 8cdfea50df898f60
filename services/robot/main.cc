// caging-robot: one Robotino. It owns that robot's dynamics: it publishes its state, applies the wheel torques it
// is commanded (clipped per wheel) with the contact force the environment measured, and integrates.
//
//   caging-robot --id K --config FILE [--coordinator-id C] [--domain D] [--transport shm|udp] [--discovery-server IP:PORT]
//                [--profiles FILE] [--stats FILE]
//
// Lockstep: period `tick` runs when both the command and the environment's measurement for `tick` are in. A
// command for another tick, from an unexpected coordinator, or carrying a NaN or infinity is rejected, counted and
// never applied. Exit code: 0 when the coordinator ends the mission, 2 bad input, 3 a runtime error.
#include <csignal>
#include <iostream>
#include <unistd.h>

#include "caging/physics.h"
#include "wire.h"

namespace {

volatile std::sig_atomic_t stop_requested = 0;
void OnSignal(int) { stop_requested = 1; }

constexpr auto kStartTimeout = std::chrono::seconds(30);
constexpr auto kStepTimeout = std::chrono::seconds(10);

}  // namespace

int main(int argc, char** argv) {
  using namespace caging;
  std::signal(SIGINT, OnSignal);
  std::signal(SIGTERM, OnSignal);
  wire::ServiceOptions options;
  Scene scene;
  int id = -1;
  std::uint32_t coordinator_id = 1;  // the only coordinator whose commands are applied
  try {
    std::vector<std::string> value_flags = wire::ServiceValueFlags();
    value_flags.push_back("--id");
    value_flags.push_back("--coordinator-id");
    const CommandLine flags(argc, argv, value_flags, {});
    options = wire::ReadServiceOptions(flags);
    id = static_cast<int>(flags.GetUint("--id", 0));
    coordinator_id = static_cast<std::uint32_t>(flags.GetUint("--coordinator-id", 1));
    if (!flags.has("--id")) throw UsageError("--id is required");
    scene = wire::LoadServiceScene(options.config);
    if (id >= scene.robots()) {
      throw UsageError("--id " + std::to_string(id) + ": the scene has robots 0.." + std::to_string(scene.robots() - 1));
    }
  } catch (const std::exception& e) {
    std::cerr << "caging-robot: " << e.what() << "\n";
    return 2;
  }
  const std::string name = "robot-" + std::to_string(id);
  wire::ProcessStartUnixNs();  // fixes this process's start time now
  try {
    const RobotinoModel model(scene.robot);
    caging::dds::Bus bus(name, options.bus);
    caging::dds::Writer<msg::AnnouncePubSubType> announce(bus, wire::kAnnounceTopic, "announce");
    caging::dds::Writer<msg::RobotStatePubSubType> state_out(bus, wire::kRobotStateTopic, "control");
    caging::dds::Reader<msg::RobotCommandPubSubType> commands(bus, wire::kCommandTopic, "control");
    caging::dds::Reader<msg::RobotEnvironmentPubSubType> environment(bus, wire::kEnvironmentTopic, "control");
    caging::dds::Reader<msg::StepStatusPubSubType> status(bus, wire::kStatusTopic, "control");
    caging::dds::Reader<msg::AnnouncePubSubType> announcements(bus, wire::kAnnounceTopic, "announce");
    wire::Announce(announce, name, "robot", id, scene.digest);

    TeamState team(scene.robots());  // only this robot's entries are used
    team.q.segment<3>(3 * id) = scene.robot_start[id];
    Eigen::Vector3d applied = Eigen::Vector3d::Zero();
    long sent = 0, received = 0, rejected = 0;
    const auto wait_start = std::chrono::steady_clock::now();
    // Reliable, volatile topics deliver only to matched readers: wait for the environment, the coordinator and the
    // recorder before the first state.
    // Of two processes for one robot, the one that started later refuses to run.
    const std::uint64_t started = wire::ProcessStartUnixNs();
    const auto me = static_cast<int32_t>(getpid());
    auto earlier_instance = [&]() -> int {
      std::lock_guard<std::mutex> lock(bus.mutex());
      for (auto& q = announcements.queue(); !q.empty(); q.pop_front()) {
        const msg::Announce& a = q.front();
        if (a.participant().to_string() != name || a.pid() == me) continue;
        if (a.started_unix_ns() < started || (a.started_unix_ns() == started && a.pid() < me)) return a.pid();
      }
      return 0;
    };
    while (state_out.matched() < 3) {
      if (const int other = earlier_instance()) {
        std::cerr << name << ": robot " << id << " is already running (pid " << other << "): refusing to start\n";
        return 2;
      }
      if (stop_requested || std::chrono::steady_clock::now() - wait_start > kStartTimeout) {
        std::cerr << name << ": the environment, coordinator and recorder did not appear\n";
        return 3;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }

    std::uint64_t tick = 0;
    bool finished = false;
    msg::RobotCommand command;
    msg::RobotEnvironment measured;
    while (!finished && !stop_requested) {
      msg::RobotState out = wire::ToMessage(id, tick, team, applied);
      state_out.Write(out);
      ++sent;
      bool have_command = false, have_environment = false;
      const bool ready = bus.WaitUntil(
          [&] {
            for (auto& q = commands.queue(); !q.empty(); q.pop_front()) {
              const msg::RobotCommand& c = q.front();
              if (static_cast<int>(c.robot_id()) != id) continue;
              ++received;
              const char* reason = !wire::IsFinite(c)                   ? "not finite"
                                   : c.coordinator_id() != coordinator_id ? "from an unexpected coordinator"
                                   : c.tick() != tick                     ? "for another tick"
                                                                          : nullptr;
              if (reason) {
                ++rejected;
                std::cerr << name << ": rejected a command for tick " << c.tick() << " from coordinator "
                          << c.coordinator_id() << " at tick " << tick << ": " << reason << "\n";
                continue;
              }
              command = c;
              have_command = true;
            }
            for (auto& q = environment.queue(); !q.empty(); q.pop_front()) {
              if (static_cast<int>(q.front().robot_id()) != id || q.front().tick() != tick) continue;
              measured = q.front();
              have_environment = true;
            }
            for (auto& q = status.queue(); !q.empty(); q.pop_front()) {
              if (q.front().finished()) finished = true;
            }
            return finished || (have_command && have_environment) || stop_requested;
          },
          kStepTimeout);
      if (finished || stop_requested) break;
      if (!ready) {
        std::cerr << name << ": no command or measurement for tick " << tick << " within 10 s\n";
        return 3;
      }
      const Eigen::Vector3d torques(command.wheel_torques()[0], command.wheel_torques()[1], command.wheel_torques()[2]);
      const Eigen::Vector2d contact(measured.contact_force()[0], measured.contact_force()[1]);
      AdvanceRobot(model, scene.dt_s, scene.contact.substeps, torques, contact, team.q.segment<3>(3 * id),
                   team.qdot.segment<3>(3 * id));
      applied = model.ClipWheelTorques(torques);
      ++tick;
    }
    wire::WriteFigures(options.stats_file, {{"ticks", static_cast<double>(tick)},
                                            {"samples_sent", static_cast<double>(sent)},
                                            {"commands_received", static_cast<double>(received)},
                                            {"commands_rejected", static_cast<double>(rejected)}});
    return 0;
  } catch (const std::exception& e) {
    std::cerr << name << ": " << e.what() << "\n";
    return 3;
  }
}
