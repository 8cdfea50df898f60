// caging-pingpong: the transport's own floor for the distributed system's benchmark, with the control loop's
// messages and QoS and no work between them.
//
// One to one: the pinger sends a RobotState, the echo answers each with a TeamCommand for three robots.
//
//   caging-pingpong --role echo --domain D [--transport shm|udp]            (runs until the pinger is done)
//   caging-pingpong --role ping --domain D [--transport shm|udp] [--count N]
//
// One to a team, the two hops of a lockstep tick that fan out and in: the hub sends one TeamCommand for N robots,
// which N robot processes read, and waits until each has answered with its RobotState.
//
//   caging-pingpong --role fan-robot --id K --robots N --domain D           (runs until the hub is done)
//   caging-pingpong --role fan-hub --robots N --domain D [--count C]
//
// --cpu-idle poll (any role; default halt) keeps the host's idle CPUs polling while it runs, as caging-launch does
// for a mission (wire::IdleCpuPolling): the floor is then measured as the missions run.
//
// Exit code: 0 done, 2 bad input, 3 a runtime error (a profile file that cannot be loaded, the
// answering processes not there, no answer for 5 s).
//
// The pinger and the hub print: round trips, median and 99th percentile of the round trip, and the median one-way
// latency (half the round trip), in microseconds.
#include <cstdio>
#include <iostream>
#include <limits>
#include <optional>

#include "wire.h"

namespace {

using namespace caging;
using caging::dds::Bus;

constexpr std::uint64_t kLastTick = std::numeric_limits<std::uint64_t>::max();  // the end, sent once

msg::TeamCommand CommandFor(std::uint64_t tick, int robots, std::uint64_t stamp_ns) {
  msg::TeamCommand c;
  c.tick(tick);
  c.wheel_torques(std::vector<double>(3 * robots, 0.0));
  c.state_stamps_ns(std::vector<std::uint64_t>(robots, stamp_ns));
  wire::SetWorld(ObjectState{}, Eigen::VectorXd::Zero(3 * robots), &c);
  return c;
}

// Timed round trips after 100 of warm-up: send(k) starts trip k, answered(k) under the bus's lock says whether it
// has come back.
template <class Send, class Answered>
int TimeRoundTrips(Bus& bus, long count, const Send& send, const Answered& answered) {
  std::vector<double> rtt_us;
  for (long k = 0; k < count + 100 && !wire::StopRequested(); ++k) {
    const std::uint64_t sent = wire::NowNs();
    send(static_cast<std::uint64_t>(k));
    if (!bus.WaitUntil([&] { return answered(static_cast<std::uint64_t>(k)) || wire::StopRequested(); },
                       std::chrono::seconds(5)) ||
        wire::StopRequested()) {
      std::cerr << "caging-pingpong: no answer to round trip " << k << "\n";
      return 3;
    }
    if (k >= 100) rtt_us.push_back((static_cast<double>(wire::NowNs()) - static_cast<double>(sent)) * 1e-3);
  }
  send(kLastTick);
  auto [p50, p99] = wire::MedianAndP99(&rtt_us);
  std::printf("round_trips %zu rtt_us_p50 %.1f rtt_us_p99 %.1f one_way_us_p50 %.1f\n", rtt_us.size(), p50, p99,
              p50 / 2);
  return 0;
}

// Answers every sample of In read from in_topic with the Out answer(sample) makes, until the last tick.
template <class In, class Out, class MakeAnswer>
int AnswerEach(Bus& bus, const char* in_topic, const char* out_topic, const MakeAnswer& answer) {
  caging::dds::Reader<In> in(bus, in_topic, "control");
  caging::dds::Writer<Out> out(bus, out_topic, "control");
  bool done = false;
  while (!done && !wire::StopRequested()) {
    std::vector<typename In::type> got;
    bus.WaitUntil(
        [&] {
          for (auto& q = in.queue(); !q.empty(); q.pop_front()) got.push_back(q.front());
          return !got.empty() || wire::StopRequested();
        },
        std::chrono::seconds(30));
    if (got.empty()) return 0;
    for (const auto& sample : got) {
      done = done || sample.tick() == kLastTick;
      auto reply = answer(sample);
      out.Write(reply);
    }
  }
  return 0;
}

// Waits until the writer has matched `readers` readers, and a little longer for the answering side to match back.
// False when they did not all appear within 30 s.
template <class W>
bool AwaitReaders(const W& writer, int readers) {
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  while (writer.matched() < readers && !wire::StopRequested()) {
    if (std::chrono::steady_clock::now() > give_up) {
      std::cerr << "caging-pingpong: " << writer.matched() << " of " << readers << " answering processes appeared\n";
      return false;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  return true;
}

int Ping(Bus& bus, long count) {
  caging::dds::Writer<msg::RobotStatePubSubType> pings(bus, wire::kRobotStateTopic, "control");
  caging::dds::Reader<msg::TeamCommandPubSubType> pongs(bus, wire::kCommandTopic, "control");
  if (!AwaitReaders(pings, 1)) return 3;
  const TeamState team(1);
  bool back = false;
  const int code = TimeRoundTrips(
      bus, count,
      [&](std::uint64_t k) {
        back = false;
        msg::RobotState s = wire::ToMessage(0, k, team, Eigen::Vector3d::Zero(), wire::NowNs());
        pings.Write(s);
      },
      [&](std::uint64_t k) {
        for (auto& q = pongs.queue(); !q.empty(); q.pop_front()) back = back || q.front().tick() == k;
        return back;
      });
  // The end (kLastTick) must reach every answering process before this one goes. Written just before the
  // participant was deleted, it did not reach an answering process 2 times in 7, which then waited 30 s.
  pings.AwaitAcknowledged();
  return code;
}

int FanHub(Bus& bus, int robots, long count) {
  caging::dds::Writer<msg::TeamCommandPubSubType> commands(bus, wire::kCommandTopic, "control");
  caging::dds::Reader<msg::RobotStatePubSubType> states(bus, wire::kRobotStateTopic, "control");
  if (!AwaitReaders(commands, robots)) return 3;
  std::vector<bool> answered(robots);
  int missing = 0;
  const int code = TimeRoundTrips(
      bus, count,
      [&](std::uint64_t k) {
        std::fill(answered.begin(), answered.end(), false);
        missing = robots;
        msg::TeamCommand c = CommandFor(k, robots, wire::NowNs());
        commands.Write(c);
      },
      [&](std::uint64_t k) {
        for (auto& q = states.queue(); !q.empty(); q.pop_front()) {
          const std::uint32_t id = q.front().robot_id();
          if (q.front().tick() == k && id < answered.size() && !answered[id]) {
            answered[id] = true;
            --missing;
          }
        }
        return missing == 0;
      });
  commands.AwaitAcknowledged();  // the end, as in Ping
  return code;
}

}  // namespace

int main(int argc, char** argv) {
  wire::InstallStopSignals();
  caging::dds::BusOptions options;
  std::string role;
  long count = 5000;
  int robots = 3, id = 0;
  bool idle_cpu_polling = false;
  try {
    std::vector<Flag> declared = wire::BusFlags();
    declared.insert(declared.end(), {{"--role", "ping|echo|fan-hub|fan-robot", "which end of the measurement"},
                                     {"--count", "N", "round trips (default 5000)"},
                                     {"--robots", "N", "fan-hub and fan-robot: the team (default 3)"},
                                     {"--id", "K", "fan-robot: which robot"},
                                     {"--cpu-idle", "poll|halt", "keep the idle CPUs polling (default halt)"}});
    const CommandLine flags("caging-pingpong", "The transport's floor: round trips over Fast DDS.", argc, argv,
                            declared);
    if (flags.help_asked()) {
      std::cout << flags.help();
      return 0;
    }
    role = flags.Required("--role");
    if (role != "ping" && role != "echo" && role != "fan-hub" && role != "fan-robot") {
      throw UsageError("--role must be 'ping', 'echo', 'fan-hub' or 'fan-robot', got '" + role + "'");
    }
    options = wire::ReadBusOptions(flags);
    count = static_cast<long>(flags.GetUint("--count", 5000));
    const std::uint64_t team = flags.GetUint("--robots", 3);
    if (team < 1 || team > wire::kMaxRobots) {
      throw UsageError("--robots must lie in [1, " + std::to_string(wire::kMaxRobots) + "], got " +
                       std::to_string(team));
    }
    robots = static_cast<int>(team);
    const std::uint64_t robot = flags.GetUint("--id", 0);
    if (robot >= team) throw UsageError("--id must be below --robots, got " + std::to_string(robot));
    id = static_cast<int>(robot);
    idle_cpu_polling = wire::ReadCpuIdle(flags, false);
  } catch (const std::exception& e) {
    std::cerr << "caging-pingpong: " << e.what() << "\n";
    return 2;
  }
  try {
    std::optional<wire::IdleCpuPolling> polling;
    if (idle_cpu_polling) polling.emplace("caging-pingpong");
    Bus bus("pingpong-" + role, options);
    if (role == "ping") return Ping(bus, count);
    if (role == "fan-hub") return FanHub(bus, robots, count);
    if (role == "echo") {
      return AnswerEach<msg::RobotStatePubSubType, msg::TeamCommandPubSubType>(
          bus, wire::kRobotStateTopic, wire::kCommandTopic,
          [](const msg::RobotState& s) { return CommandFor(s.tick(), 3, s.stamp_ns()); });
    }
    const TeamState team(robots);
    return AnswerEach<msg::TeamCommandPubSubType, msg::RobotStatePubSubType>(
        bus, wire::kCommandTopic, wire::kRobotStateTopic,
        [&](const msg::TeamCommand& c) { return wire::ToMessage(id, c.tick(), team, Eigen::Vector3d::Zero(), wire::NowNs()); });
  } catch (const std::exception& e) {
    std::cerr << "caging-pingpong: " << e.what() << "\n";
    return 3;
  }
}
