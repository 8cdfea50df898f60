// caging-pingpong, the benchmark's transport floor (deploy/bench-distributed.sh), run as the script runs it, on a
// domain id of its own (89): both patterns measure every round trip asked for and end on their own, bad flags are
// refused, and nothing is left behind.
#include <gtest/gtest.h>

#include <chrono>
#include <regex>
#include <set>
#include <string>
#include <vector>

#include "processes.h"

namespace caging::testing {
namespace {

constexpr int kDomain = 89;

// The figures a pinger or a hub prints: round trips, then p50 and p99 of the round trip, in microseconds.
struct RoundTrips {
  long count = -1;
  double p50 = -1, p99 = -1;
};

RoundTrips ParseRoundTrips(const std::string& output) {
  std::smatch m;
  RoundTrips r;
  if (std::regex_search(output, m, std::regex(R"(round_trips (\d+) rtt_us_p50 ([0-9.]+) rtt_us_p99 ([0-9.]+))"))) {
    r.count = std::stol(m[1]);
    r.p50 = std::stod(m[2]);
    r.p99 = std::stod(m[3]);
  }
  return r;
}

std::vector<std::string> PingPong(const std::vector<std::string>& args) {
  std::vector<std::string> command = {Bin("caging-pingpong"), "--domain", std::to_string(kDomain)};
  command.insert(command.end(), args.begin(), args.end());
  return command;
}

TEST(PingPong, OneToOneAndFanOutTimeEveryRoundTripAndEnd) {
  const fs::path dir = ScratchDirectory("pingpong");
  const std::set<std::string> files_before = SharedMemoryFiles();
  {
    Process echo = Start(PingPong({"--role", "echo"}), dir / "echo.out");
    Process ping = Start(PingPong({"--role", "ping", "--count", "300"}), dir / "ping.out");
    ASSERT_EQ(ping.WaitFor(std::chrono::seconds(60)), 0) << ReadFile(dir / "ping.out");
    EXPECT_EQ(echo.WaitFor(std::chrono::seconds(20)), 0) << "the echo ends with the pinger's last sample";
    const RoundTrips r = ParseRoundTrips(ReadFile(dir / "ping.out"));
    EXPECT_EQ(r.count, 300) << ReadFile(dir / "ping.out");
    EXPECT_GT(r.p50, 0);
    EXPECT_GE(r.p99, r.p50);
  }
  {
    const int robots = 3;
    std::vector<Process> team;
    for (int i = 0; i < robots; ++i) {
      team.push_back(Start(PingPong({"--role", "fan-robot", "--id", std::to_string(i), "--robots", std::to_string(robots)}),
                           dir / ("robot-" + std::to_string(i) + ".out")));
    }
    Process hub = Start(PingPong({"--role", "fan-hub", "--robots", std::to_string(robots), "--count", "300"}),
                        dir / "hub.out");
    ASSERT_EQ(hub.WaitFor(std::chrono::seconds(60)), 0) << ReadFile(dir / "hub.out");
    for (int i = 0; i < robots; ++i) EXPECT_EQ(team[i].WaitFor(std::chrono::seconds(20)), 0) << "robot " << i;
    const RoundTrips r = ParseRoundTrips(ReadFile(dir / "hub.out"));
    EXPECT_EQ(r.count, 300) << ReadFile(dir / "hub.out");
    EXPECT_GT(r.p50, 0);
    EXPECT_GE(r.p99, r.p50);
  }
  EXPECT_TRUE(ProcessesOnDomain(kDomain).empty());
  EXPECT_TRUE(SharedMemoryFilesAddedSince(files_before).empty());
}

// Usage errors exit 2, a profile file that cannot be loaded 3 (as the services do), each with a message naming it.
TEST(PingPong, BadInputIsRefusedWithItsName) {
  const fs::path dir = ScratchDirectory("pingpong-bad");
  struct Case {
    std::vector<std::string> command;
    int exit_code;
    std::string message;
  };
  const std::vector<Case> cases = {
      {PingPong({"--role", "bounce"}), 2, "--role must be 'ping', 'echo', 'fan-hub' or 'fan-robot', got 'bounce'"},
      {PingPong({"--role", "fan-robot", "--robots", "2", "--id", "2"}), 2, "--id must be below --robots, got 2"},
      {PingPong({"--role", "fan-hub", "--robots", "0"}), 2, "--robots must lie in [1, "},
      {{Bin("caging-pingpong"), "--role", "ping", "--domain", "300"}, 2, "--domain must lie in [0, 232], got 300"},
      {PingPong({"--role", "ping", "--profiles", (dir / "missing.xml").string()}), 3, "cannot load the QoS profiles"},
  };
  for (const Case& c : cases) {
    Process p = Start(c.command, dir / "bad.out");
    EXPECT_EQ(p.WaitFor(std::chrono::seconds(20)), c.exit_code) << ReadFile(dir / "bad.out");
    EXPECT_NE(ReadFile(dir / "bad.out").find(c.message), std::string::npos) << ReadFile(dir / "bad.out");
  }
  EXPECT_TRUE(ProcessesOnDomain(kDomain).empty());
}

}  // namespace
}  // namespace caging::testing
