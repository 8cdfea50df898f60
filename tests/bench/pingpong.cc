// caging-pingpong: the transport's own floor for the distributed system's benchmark. One process sends a RobotState
// (the size and QoS of the control loop's), the other answers each with a TeamCommand for three robots; the round
// trip is timed.
//
//   caging-pingpong --role echo --domain D [--transport shm|udp]            (runs until the pinger is done)
//   caging-pingpong --role ping --domain D [--transport shm|udp] [--count N]
//
// The pinger prints: round trips, median and 99th percentile of the round trip and the median one-way latency
// (half the round trip), in microseconds.
#include <cstdio>
#include <iostream>
#include <limits>

#include "wire.h"

using namespace caging;

int main(int argc, char** argv) {
  wire::InstallStopSignals();
  caging::dds::BusOptions options;
  std::string role;
  long count = 5000;
  try {
    std::vector<std::string> value_flags = wire::BusValueFlags();
    value_flags.insert(value_flags.end(), {"--role", "--count"});
    const CommandLine flags(argc, argv, value_flags, {});
    role = flags.Required("--role");
    if (role != "ping" && role != "echo") throw UsageError("--role must be 'ping' or 'echo'");
    options = wire::ReadBusOptions(flags);
    count = static_cast<long>(flags.GetUint("--count", 5000));
  } catch (const std::exception& e) {
    std::cerr << "caging-pingpong: " << e.what() << "\n";
    return 2;
  }
  caging::dds::Bus bus("pingpong-" + role, options);
  if (role == "echo") {
    caging::dds::Reader<msg::RobotStatePubSubType> pings(bus, wire::kRobotStateTopic, "control");
    caging::dds::Writer<msg::TeamCommandPubSubType> pongs(bus, wire::kCommandTopic, "control");
    bool done = false;
    while (!done && !wire::StopRequested()) {
      std::vector<msg::RobotState> got;
      bus.WaitUntil(
          [&] {
            for (auto& q = pings.queue(); !q.empty(); q.pop_front()) got.push_back(q.front());
            return !got.empty() || wire::StopRequested();
          },
          std::chrono::seconds(30));
      if (got.empty()) break;
      for (const msg::RobotState& s : got) {
        if (s.tick() == std::numeric_limits<std::uint64_t>::max()) done = true;
        msg::TeamCommand c;
        c.tick(s.tick());
        c.wheel_torques(std::vector<double>(9, 0.0));
        c.state_stamps_ns(std::vector<std::uint64_t>(3, s.stamp_ns()));
        wire::SetWorld(ObjectState{}, Eigen::VectorXd::Zero(9), &c);
        pongs.Write(c);
      }
    }
    return 0;
  }
  caging::dds::Writer<msg::RobotStatePubSubType> pings(bus, wire::kRobotStateTopic, "control");
  caging::dds::Reader<msg::TeamCommandPubSubType> pongs(bus, wire::kCommandTopic, "control");
  while (pings.matched() < 1 && !wire::StopRequested()) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  std::this_thread::sleep_for(std::chrono::milliseconds(500));  // let the echo's writer match us too
  std::vector<double> rtt_us;
  TeamState team(1);
  for (long k = 0; k < count + 100 && !wire::StopRequested(); ++k) {
    msg::RobotState s = wire::ToMessage(0, static_cast<std::uint64_t>(k), team, Eigen::Vector3d::Zero());
    const std::uint64_t sent = s.stamp_ns();
    pings.Write(s);
    bool back = false;
    bus.WaitUntil(
        [&] {
          for (auto& q = pongs.queue(); !q.empty(); q.pop_front()) back = back || q.front().tick() == static_cast<std::uint64_t>(k);
          return back || wire::StopRequested();
        },
        std::chrono::seconds(5));
    if (!back) {
      std::cerr << "caging-pingpong: no answer to round trip " << k << "\n";
      return 3;
    }
    if (k >= 100) rtt_us.push_back((static_cast<double>(caging::dds::NowNs()) - static_cast<double>(sent)) * 1e-3);  // after warm-up
  }
  msg::RobotState last = wire::ToMessage(0, std::numeric_limits<std::uint64_t>::max(), team, Eigen::Vector3d::Zero());
  pings.Write(last);
  auto [p50, p99] = wire::MedianAndP99(&rtt_us);
  std::printf("round_trips %zu rtt_us_p50 %.1f rtt_us_p99 %.1f one_way_us_p50 %.1f\n", rtt_us.size(), p50, p99, p50 / 2);
  return 0;
}
