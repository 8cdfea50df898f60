// caging-coordinator: the decision agent and the task hierarchy (MissionControl). From the robots' states and the
// environment's measurements it computes every robot's wheel torques, broadcasts them, and publishes the phase and
// what the controller computed for each period.
//
//   caging-coordinator --config FILE [--agent dtmc|fsm] [--seed N] [--id ID] [--domain D] [--transport shm|udp]
//                      [--discovery-server IP:PORT] [--profiles FILE] [--stats FILE]
//
// Lockstep: period `tick` runs when every robot's state, every robot's measurement and the object for `tick` are in.
// Realtime (--mode realtime): a period every dt of wall-clock time with the newest inputs.
// The mission's end is published as a StepStatus with `finished` set. Exit code: 0 when the mission ended (done or
// out of time), 2 bad input, 3 a runtime error or a numerical fault.
#include <algorithm>
#include <iostream>
#include <map>
#include <optional>
#include <sstream>

#include "caging/mission_control.h"
#include "wire.h"

int main(int argc, char** argv) {
  using namespace caging;
  wire::InstallStopSignals();
  wire::ServiceOptions options;
  Scene scene;
  AgentKind agent = AgentKind::kDtmc;
  std::uint64_t seed = 0;
  std::uint32_t coordinator_id = 1;
  wire::Mode mode = wire::Mode::kLockstep;
  try {
    std::vector<std::string> value_flags = wire::ServiceValueFlags();
    for (const char* f : {"--agent", "--seed", "--id", "--mode"}) value_flags.push_back(f);
    const CommandLine flags(argc, argv, value_flags, {});
    options = wire::ReadServiceOptions(flags);
    scene = wire::LoadServiceScene(options.config);
    const std::string agent_name = flags.Get("--agent", "dtmc");
    if (agent_name != "dtmc" && agent_name != "fsm") {
      throw UsageError("--agent must be 'dtmc' or 'fsm', got '" + agent_name + "'");
    }
    agent = agent_name == "dtmc" ? AgentKind::kDtmc : AgentKind::kFsm;
    seed = flags.GetUint("--seed", scene.agent.default_seed);
    coordinator_id = static_cast<std::uint32_t>(flags.GetUint("--id", 1));
    mode = wire::ParseMode(flags.Get("--mode", "lockstep"));
  } catch (const std::exception& e) {
    std::cerr << "caging-coordinator: " << e.what() << "\n";
    return 2;
  }
  try {
    const int n = scene.robots();
    MissionControl control(scene, agent, seed);
    caging::dds::Bus bus("coordinator", options.bus);
    caging::dds::Writer<msg::AnnouncePubSubType> announce(bus, wire::kAnnounceTopic, "announce");
    const char* control_profile = wire::ControlProfile(mode);
    caging::dds::Writer<msg::RobotCommandPubSubType> command_out(bus, wire::kCommandTopic, control_profile);
    caging::dds::Writer<msg::StepStatusPubSubType> status_out(bus, wire::kStatusTopic, "control");
    caging::dds::Reader<msg::RobotStatePubSubType> states(bus, wire::kRobotStateTopic, control_profile);
    caging::dds::Reader<msg::RobotEnvironmentPubSubType> environment(bus, wire::kEnvironmentTopic, control_profile);
    caging::dds::Reader<msg::ObjectStatePubSubType> objects(bus, wire::kObjectTopic, control_profile);
    caging::dds::Reader<msg::AnnouncePubSubType> announcements(bus, wire::kAnnounceTopic, "announce");
    wire::Announce(announce, "coordinator", "coordinator", -1, scene.digest);

    // No mission starts with a participant that loaded another scene: every robot, the environment and the recorder
    // must have announced the same digest.
    std::map<std::string, std::uint64_t> digests;
    std::string mismatch;
    auto everyone_announced = [&] {
      std::lock_guard<std::mutex> lock(bus.mutex());
      for (auto& q = announcements.queue(); !q.empty(); q.pop_front()) {
        digests[q.front().participant().to_string()] = q.front().config_digest();
      }
      int expected = 0;
      for (const auto& [who, digest] : digests) {
        if (digest != scene.digest && mismatch.empty()) {
          std::ostringstream what;
          what << who << " loaded another scene (config digest " << std::hex << digest << ", ours " << scene.digest
               << "): not starting the mission";
          mismatch = what.str();
        }
        if (who.rfind("robot-", 0) == 0 || who == "environment" || who == "recorder") ++expected;
      }
      return expected >= n + 2;
    };
    const auto wait_start = std::chrono::steady_clock::now();
    for (;;) {
      const bool announced = everyone_announced();  // first: a mismatch is reported however far matching got
      if (!mismatch.empty()) {
        std::cerr << "coordinator: " << mismatch << "\n";
        return 2;
      }
      if (announced && command_out.matched() >= n && status_out.matched() >= n + 2) {
        std::cerr << "coordinator: all " << n + 2 << " participants matched after "
                  << std::chrono::duration<double>(std::chrono::steady_clock::now() - wait_start).count() << " s\n";
        break;
      }
      if (wire::StopRequested() || std::chrono::steady_clock::now() - wait_start > wire::kStartTimeout) {
        std::cerr << "coordinator: the robots, environment and recorder did not appear (commands matched by "
                  << command_out.matched() << " of " << n << " robots, status by " << status_out.matched() << " of "
                  << n + 2 << " readers, " << digests.size() << " participants announced)\n";
        return 3;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }

    TeamState team(n);
    ObjectState object;
    ProximityTable proximity;
    proximity.Resize(n, static_cast<int>(scene.obstacles.size()));
    Eigen::VectorXd contact = Eigen::VectorXd::Zero(3 * n);
    std::vector<bool> have_state(n), have_environment(n), fresh_environment(n);
    std::vector<std::uint64_t> state_stamp(n, 0);
    bool have_object = false, fresh_object = false;
    StepRecord record;
    long received = 0, sent = 0;
    std::uint64_t tick = 0;
    // Takes inputs: those of `wanted` in lockstep, counting what is still missing; the newest in realtime.
    auto drain = [&](std::optional<std::uint64_t> wanted, int* missing) {
      for (auto& q = states.queue(); !q.empty(); q.pop_front()) {
        const msg::RobotState& s = q.front();
        ++received;
        const int i = static_cast<int>(s.robot_id());
        if (i < 0 || i >= n || !wire::IsFinite(s) || (wanted && (s.tick() != *wanted || have_state[i]))) continue;
        wire::FromMessage(s, &team);
        state_stamp[i] = s.stamp_ns();
        if (!have_state[i] && missing) --*missing;
        have_state[i] = true;
      }
      for (auto& q = environment.queue(); !q.empty(); q.pop_front()) {
        const msg::RobotEnvironment& e = q.front();
        ++received;
        const int i = static_cast<int>(e.robot_id());
        if (i < 0 || i >= n || (wanted && (e.tick() != *wanted || have_environment[i]))) continue;
        wire::FromMessage(e, &proximity, &contact);
        if (!have_environment[i] && missing) --*missing;
        have_environment[i] = true;
        fresh_environment[i] = true;
      }
      for (auto& q = objects.queue(); !q.empty(); q.pop_front()) {
        ++received;
        if (wanted && (q.front().tick() != *wanted || have_object)) continue;
        object = wire::FromMessage(q.front());
        if (!have_object && missing) --*missing;
        have_object = true;
        fresh_object = true;
      }
    };
    // One period from the inputs at hand. Returns false when the mission is over.
    long misses_at_start = 0;
    auto misses = [&] { return states.deadline_misses() + environment.deadline_misses() + objects.deadline_misses(); };
    auto period_of_control = [&]() -> int {
      if (tick == 0) misses_at_start = misses();  // the first control period: the mission runs
      if (tick > 0) control.Conclude(team, object);  // the state the last period reached
      if (control.finished()) return 0;
      const ControlOutput& out = control.Control(team, object, proximity, contact, &record);
      if (!out.wheel_torques.allFinite() || !out.wrench_body.allFinite() || !std::isfinite(out.alpha)) {
        std::cerr << "coordinator: " << NumericalFault(record.step, record.time_s, "controller output").what() << "\n";
        return 3;
      }
      for (int i = 0; i < n; ++i) {
        msg::RobotCommand c;
        c.robot_id(static_cast<uint32_t>(i));
        c.tick(tick);
        c.coordinator_id(coordinator_id);
        c.wheel_torques({out.wheel_torques(3 * i), out.wheel_torques(3 * i + 1), out.wheel_torques(3 * i + 2)});
        c.stamp_ns(caging::dds::NowNs());
        c.state_stamp_ns(state_stamp[i]);
        command_out.Write(c);
      }
      msg::StepStatus s = wire::ToStatus(tick, coordinator_id, record, control.phase(), control.Outcome());
      status_out.Write(s);
      sent += n + 1;
      ++tick;
      return 1;
    };
    if (mode == wire::Mode::kLockstep) {
      for (;;) {
        std::fill(have_state.begin(), have_state.end(), false);
        std::fill(have_environment.begin(), have_environment.end(), false);
        have_object = false;
        int missing = 2 * n + 1;
        const bool ready = bus.WaitUntil(
            [&] {
              drain(tick, &missing);
              return missing == 0 || wire::StopRequested();
            },
            tick == 0 ? wire::kStartTimeout : wire::kStepTimeout);
        if (wire::StopRequested()) return 3;
        if (!ready) {
          std::cerr << "coordinator: inputs for tick " << tick << " missing after 10 s\n";
          return 3;
        }
        const int result = period_of_control();
        if (result != 1) {
          if (result == 3) return 3;
          break;
        }
      }
    } else {
      // Control as soon as every measurement of the period is in, or at the middle of the period with what is newest.
      wire::Period period(scene.dt_s);
      for (;;) {
        bus.WaitUntil(
            [&] {
              drain(std::nullopt, nullptr);
              return wire::StopRequested() || (fresh_object && std::all_of(fresh_environment.begin(), fresh_environment.end(),
                                                                    [](bool b) { return b; }));
            },
            period.NextMiddle() - std::chrono::steady_clock::now());
        if (wire::StopRequested()) return 3;
        const bool everything = have_object && std::all_of(have_state.begin(), have_state.end(), [](bool b) { return b; }) &&
                                std::all_of(have_environment.begin(), have_environment.end(), [](bool b) { return b; });
        std::fill(fresh_environment.begin(), fresh_environment.end(), false);
        fresh_object = false;
        if (everything) {  // else the first measurements are still on their way
          const int result = period_of_control();
          if (result != 1) {
            if (result == 3) return 3;
            break;
          }
        }
        period.Wait();  // once per period: the mission's clock is the control periods
      }
    }
    const long misses_during_mission = misses() - misses_at_start;  // before the others stop on the end below
    msg::StepStatus end = wire::ToStatus(tick, coordinator_id, record, control.phase(), control.Outcome());
    end.finished(true);
    end.phase(static_cast<uint8_t>(control.phase()));
    status_out.Write(end);
    // Let the reliable end-of-mission sample reach every reader before the participant goes.
    status_out.raw()->wait_for_acknowledgments(eprosima::fastrtps::Duration_t(2, 0));
    wire::WriteFigures(options.stats_file,
                       {{"ticks", static_cast<double>(tick)},
                        {"samples_sent", static_cast<double>(sent + 1)},
                        {"samples_received", static_cast<double>(received)},
                        {"deadline_misses", static_cast<double>(misses_during_mission)},
                        {"deadline_misses_total", static_cast<double>(misses())}});
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "coordinator: " << e.what() << "\n";
    return 3;
  }
}
