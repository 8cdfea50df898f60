// caging-environment: the world. It owns the obstacles (FCL shapes from the config) and the caged object with its
// contacts: for every control period it measures every robot's proximity to every obstacle (FCL nearest points)
// and the contact forces, publishes them, and advances the object.
//
//   caging-environment --config FILE [--mode lockstep|realtime] [--state-file PATH] [--domain D]
//                      [--transport shm|udp] [--discovery-server IP:PORT] [--profiles FILE] [--stats FILE]
//
// --state-file keeps the object's state across processes: an environment restarted after a crash resumes the
// object where it was.
// Lockstep: period `tick` runs when every robot's state for `tick` is in. Realtime (--mode realtime): a period every
// dt of wall-clock time with the newest state of each robot. Exit code: 0 when the coordinator ends the mission,
// 2 bad input, 3 a runtime error.
#include <algorithm>
#include <iostream>
#include <optional>

#include "caging/obstacles.h"
#include "caging/physics.h"
#include "wire.h"

int main(int argc, char** argv) {
  using namespace caging;
  wire::InstallStopSignals();
  wire::ServiceOptions options;
  Scene scene;
  wire::Mode mode = wire::Mode::kLockstep;
  std::string state_path;
  try {
    std::vector<std::string> value_flags = wire::ServiceValueFlags();
    value_flags.push_back("--mode");
    value_flags.push_back("--state-file");
    const CommandLine flags(argc, argv, value_flags, {});
    options = wire::ReadServiceOptions(flags);
    mode = wire::ParseMode(flags.Get("--mode", "lockstep"));
    state_path = flags.Get("--state-file", "");
    scene = wire::LoadServiceScene(options.config);
    wire::EnterRealtimeScheduling(mode, options.realtime_priority, "environment");
  } catch (const std::exception& e) {
    std::cerr << "caging-environment: " << e.what() << "\n";
    return 2;
  }
  try {
    const int n = scene.robots();
    const RobotinoModel model(scene.robot);
    const ObstacleField obstacles(scene.obstacles, scene.obstacle_height_m);
    PhysicsWorld physics(model, obstacles, scene.object, scene.contact);
    caging::dds::Bus bus("environment", options.bus);
    caging::dds::Writer<msg::AnnouncePubSubType> announce(bus, wire::kAnnounceTopic, "announce");
    const char* control = wire::ControlProfile(mode);
    caging::dds::PerRobotWriters<msg::RobotEnvironmentPubSubType> environment_out(bus, wire::kEnvironmentTopic, control, n);
    caging::dds::Writer<msg::ObjectStatePubSubType> object_out(bus, wire::kObjectTopic, control);
    caging::dds::Reader<msg::RobotStatePubSubType> states(bus, wire::kRobotStateTopic, control);
    caging::dds::Reader<msg::StepStatusPubSubType> status(bus, wire::kStatusTopic, "control");
    wire::FaultHook faults(bus, "environment");
    wire::StateFile state_file(state_path);
    wire::Announce(announce, "environment", "environment", -1, scene.digest);

    // Each robot's measurements are read by the robot, the coordinator and the recorder; the object by the
    // coordinator and the recorder.
    const auto wait_start = std::chrono::steady_clock::now();
    while (!environment_out.EveryRobotMatched() || environment_out.matched() < 3 || object_out.matched() < 2) {
      if (wire::StopRequested() || std::chrono::steady_clock::now() - wait_start > wire::kStartTimeout) {
        std::cerr << "environment: the robots, coordinator and recorder did not appear\n";
        return 3;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }

    TeamState team(n);
    ObjectState object;
    object.position = scene.object_start;
    // A restart: the object is where it was, at rest. While this process was down the world stood still for the
    // robots too (each worked out its contact with the object as last seen), and they braked to a stop: an
    // object resumed at its old speed would run into the robots ahead of it.
    if (const auto saved = state_file.Load(2)) {
      object.position = Eigen::Vector2d((*saved)[0], (*saved)[1]);
      std::cerr << "environment: resumed the object from " << state_path << " at (" << (*saved)[0] << ", "
                << (*saved)[1] << ")\n";
    }
    std::vector<double> saved_object(2);
    ProximityTable proximity;
    proximity.Resize(n, obstacles.size());
    Eigen::VectorXd contact = Eigen::VectorXd::Zero(3 * n);
    Eigen::Vector2d push = Eigen::Vector2d::Zero();
    std::vector<bool> have(n), fresh(n);  // heard from at all; heard from since the last measurement
    long received = 0, sent = 0, deadline_misses = 0, misses_at_start = 0;
    std::uint64_t tick = 0;
    bool finished = false;
    // Takes robot states: for `tick` in lockstep (counting the robots still missing), the newest in realtime.
    auto drain = [&](std::optional<std::uint64_t> wanted, int* missing) {
      for (auto& q = states.queue(); !q.empty(); q.pop_front()) {
        const msg::RobotState& s = q.front();
        ++received;
        const int i = static_cast<int>(s.robot_id());
        if (i < 0 || i >= n || !wire::IsFinite(s) || (wanted && (s.tick() != *wanted || have[i]))) continue;
        wire::FromMessage(s, &team);
        if (!have[i] && missing) --*missing;
        have[i] = true;
        fresh[i] = true;
      }
      for (auto& q = status.queue(); !q.empty(); q.pop_front()) {
        if (q.front().finished() && !finished) {
          finished = true;
          deadline_misses = states.deadline_misses();  // what follows is the robots shutting down
        }
      }
    };
    auto measure_and_advance = [&] {
      obstacles.QueryAll(team, &proximity);
      physics.ComputeContacts(team, object, &contact, &push);
      msg::ObjectState object_message = wire::ToMessage(tick, object);
      object_out.Write(object_message);
      for (int i = 0; i < n; ++i) {
        msg::RobotEnvironment m = wire::ToMessage(i, tick, proximity, contact);
        environment_out.Write(m);
      }
      sent += n + 1;
      physics.AdvanceObject(scene.dt_s, push, &object);
      saved_object.assign({object.position.x(), object.position.y()});
      state_file.Save(saved_object);
      ++tick;
    };
    if (mode == wire::Mode::kLockstep) {
      while (!finished && !wire::StopRequested()) {
        std::fill(have.begin(), have.end(), false);
        int missing = n;
        const bool ready = bus.WaitUntil(
            [&] {
              drain(tick, &missing);
              return finished || missing == 0 || wire::StopRequested();
            },
            tick == 0 ? wire::kStartTimeout : wire::kStepTimeout);
        if (finished || wire::StopRequested()) break;
        if (!ready) {
          std::cerr << "environment: robot states for tick " << tick << " missing after 10 s\n";
          return 3;
        }
        measure_and_advance();
      }
    } else {
      // Measure as soon as every robot has reported since the last measurement, or at the middle of the period
      // with what is newest.
      wire::Period period(scene.dt_s);
      long reported_misses = 0;
      while (!finished && !wire::StopRequested()) {
        faults.Poll();
        bus.WaitUntil(
            [&] {
              drain(std::nullopt, nullptr);
              return finished || wire::StopRequested() || std::all_of(fresh.begin(), fresh.end(), [](bool b) { return b; });
            },
            period.NextMiddle() - std::chrono::steady_clock::now());
        if (finished || wire::StopRequested()) break;
        // Until every robot has been heard from once there is no world to measure.
        if (std::all_of(have.begin(), have.end(), [](bool b) { return b; })) measure_and_advance();
        if (tick == 1) misses_at_start = states.deadline_misses();  // the first measurement: the mission runs
        if (states.deadline_misses() != reported_misses) {
          reported_misses = states.deadline_misses();
          std::cerr << "environment: a robot state missed its deadline near tick " << tick << " (" << reported_misses
                    << " so far)\n";
        }
        std::fill(fresh.begin(), fresh.end(), false);
        period.Wait();  // once per period: the next states come on the next boundary
      }
    }
    wire::WriteFigures(options.stats_file, {{"ticks", static_cast<double>(tick)},
                                            {"samples_sent", static_cast<double>(sent)},
                                            {"states_received", static_cast<double>(received)},
                                            // While the mission ran: from the first measurement to its end.
                                            {"deadline_misses", static_cast<double>((finished ? deadline_misses : states.deadline_misses()) - misses_at_start)},
                                            {"deadline_misses_total", static_cast<double>(states.deadline_misses())}});
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "environment: " << e.what() << "\n";
    return 3;
  }
}
