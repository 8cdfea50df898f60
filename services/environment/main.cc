// caging-environment: the world. It owns the obstacles (FCL shapes from the config) and the caged object with its
// contacts: for every control period it measures every robot's proximity to every obstacle (FCL nearest points)
// and the contact forces, publishes them, and advances the object.
//
//   caging-environment --config FILE [--domain D] [--transport shm|udp] [--discovery-server IP:PORT]
//                      [--profiles FILE] [--stats FILE]
//
// Lockstep: period `tick` runs when every robot's state for `tick` is in. Exit code: 0 when the coordinator ends the
// mission, 2 bad input, 3 a runtime error.
#include <csignal>
#include <iostream>

#include "caging/obstacles.h"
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
  try {
    const CommandLine flags(argc, argv, wire::ServiceValueFlags(), {});
    options = wire::ReadServiceOptions(flags);
    scene = wire::LoadServiceScene(options.config);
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
    caging::dds::Writer<msg::RobotEnvironmentPubSubType> environment_out(bus, wire::kEnvironmentTopic, "control");
    caging::dds::Writer<msg::ObjectStatePubSubType> object_out(bus, wire::kObjectTopic, "control");
    caging::dds::Reader<msg::RobotStatePubSubType> states(bus, wire::kRobotStateTopic, "control");
    caging::dds::Reader<msg::StepStatusPubSubType> status(bus, wire::kStatusTopic, "control");
    wire::Announce(announce, "environment", "environment", -1, scene.digest);

    // Every robot, the coordinator and the recorder read the measurements; the coordinator and the recorder the
    // object.
    const auto wait_start = std::chrono::steady_clock::now();
    while (environment_out.matched() < n + 2 || object_out.matched() < 2) {
      if (stop_requested || std::chrono::steady_clock::now() - wait_start > kStartTimeout) {
        std::cerr << "environment: the robots, coordinator and recorder did not appear\n";
        return 3;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }

    TeamState team(n);
    ObjectState object;
    object.position = scene.object_start;
    ProximityTable proximity;
    proximity.Resize(n, obstacles.size());
    Eigen::VectorXd contact = Eigen::VectorXd::Zero(3 * n);
    Eigen::Vector2d push = Eigen::Vector2d::Zero();
    std::vector<bool> have(n);
    long received = 0, sent = 0;
    std::uint64_t tick = 0;
    bool finished = false;
    while (!finished && !stop_requested) {
      std::fill(have.begin(), have.end(), false);
      int missing = n;
      const bool ready = bus.WaitUntil(
          [&] {
            for (auto& q = states.queue(); !q.empty(); q.pop_front()) {
              const msg::RobotState& s = q.front();
              ++received;
              const int i = static_cast<int>(s.robot_id());
              if (i < 0 || i >= n || s.tick() != tick || have[i] || !wire::IsFinite(s)) continue;
              wire::FromMessage(s, &team);
              have[i] = true;
              --missing;
            }
            for (auto& q = status.queue(); !q.empty(); q.pop_front()) {
              if (q.front().finished()) finished = true;
            }
            return finished || missing == 0 || stop_requested;
          },
          kStepTimeout);
      if (finished || stop_requested) break;
      if (!ready) {
        std::cerr << "environment: robot states for tick " << tick << " missing after 10 s\n";
        return 3;
      }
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
      ++tick;
    }
    wire::WriteFigures(options.stats_file, {{"ticks", static_cast<double>(tick)},
                                            {"samples_sent", static_cast<double>(sent)},
                                            {"states_received", static_cast<double>(received)}});
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "environment: " << e.what() << "\n";
    return 3;
  }
}
