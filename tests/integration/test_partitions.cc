// Robot partitions (services/dds/bus.h) on real participants: a reader in robot 2's partition is sent robot 2's
// samples and nothing else, a reader of every robot's partition all of them, a reader outside the partitions none.
// The processes' own use of them is checked by the lockstep mission (no robot is sent another's samples).
#include <gtest/gtest.h>

#include <chrono>
#include <functional>
#include <thread>

#include "bus.h"
#include "wire.h"

namespace caging {
namespace {

dds::BusOptions TestBus() {
  dds::BusOptions options;
  options.domain = 73;
  options.profiles_file = dds::DefaultProfilesFile();
  return options;
}

// Matching is asynchronous: polled (not through the bus, whose wait conditions are checked as samples arrive).
bool WithinTenSeconds(const std::function<bool()>& condition) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (!condition() && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return condition();
}

TEST(RobotPartitions, AReaderIsSentOnlyItsRobotsSamples) {
  dds::Bus bus_a("partition-writers", TestBus());
  dds::Bus bus_b("partition-readers", TestBus());
  dds::Reader<msg::RobotCommandPubSubType> robot_2(bus_b, wire::kCommandTopic, "control", dds::RobotPartition(2));
  dds::Reader<msg::RobotCommandPubSubType> every_robot(bus_b, wire::kCommandTopic, "control",
                                                       dds::kEveryRobotPartition);
  dds::Reader<msg::RobotCommandPubSubType> no_partition(bus_b, wire::kCommandTopic, "control");
  constexpr int kRobots = 5;
  dds::PerRobotWriters<msg::RobotCommandPubSubType> commands(bus_a, wire::kCommandTopic, "control", kRobots);
  // Every robot's writer is matched by the all-robots reader; robot 2's also by robot 2's reader, and by nothing
  // else; that is the reader only robot 2's writer matched.
  auto all_matched = [&] {
    for (int robot = 0; robot < kRobots; ++robot) {
      if (commands.matched(robot) != (robot == 2 ? 2 : 1)) return false;
    }
    return true;
  };
  ASSERT_TRUE(WithinTenSeconds(all_matched));
  EXPECT_FALSE(commands.EveryRobotMatched()) << "robots 0, 1, 3 and 4 have no reader of their own";
  for (std::uint32_t tick = 0; tick < 3; ++tick) {
    for (std::uint32_t robot = 0; robot < kRobots; ++robot) {
      msg::RobotCommand command;
      command.robot_id(robot);
      command.tick(tick);
      ASSERT_TRUE(commands.Write(command));
    }
  }
  ASSERT_TRUE(bus_b.WaitUntil([&] { return every_robot.queue().size() == 3 * kRobots && robot_2.queue().size() == 3; },
                              std::chrono::seconds(10)));
  // Anything else sent to robot 2's reader would have come with the rest.
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  std::lock_guard<std::mutex> lock(bus_b.mutex());
  ASSERT_EQ(robot_2.queue().size(), 3u);
  for (std::uint64_t tick = 0; tick < 3; ++tick) {
    EXPECT_EQ(robot_2.queue()[tick].robot_id(), 2u);
    EXPECT_EQ(robot_2.queue()[tick].tick(), tick);
  }
  eprosima::fastdds::dds::SubscriptionMatchedStatus unmatched;
  no_partition.raw()->get_subscription_matched_status(unmatched);
  EXPECT_EQ(unmatched.current_count, 0) << "a reader in no partition matches no robot's writer";
  EXPECT_TRUE(no_partition.queue().empty());
}

// What the coordinator and the environment wait for before the first period: a monitor's all-robots reader
// matches every writer, and must not pass for the robots'.
TEST(RobotPartitions, EveryRobotMatchedNeedsEachRobotsOwnReader) {
  dds::Bus writers("partition-match-writers", TestBus());
  dds::Bus readers("partition-match-readers", TestBus());
  dds::PerRobotWriters<msg::RobotCommandPubSubType> commands(writers, wire::kCommandTopic, "control", 3);
  dds::Reader<msg::RobotCommandPubSubType> monitor(readers, wire::kCommandTopic, "control", dds::kEveryRobotPartition);
  dds::Reader<msg::RobotCommandPubSubType> robot_0(readers, wire::kCommandTopic, "control", dds::RobotPartition(0));
  dds::Reader<msg::RobotCommandPubSubType> robot_1(readers, wire::kCommandTopic, "control", dds::RobotPartition(1));
  ASSERT_TRUE(WithinTenSeconds([&] { return commands.matched(0) == 2 && commands.matched(1) == 2 && commands.matched(2) == 1; }));
  EXPECT_FALSE(commands.EveryRobotMatched()) << "robot 2's writer has only the monitor";
  dds::Reader<msg::RobotCommandPubSubType> robot_2(readers, wire::kCommandTopic, "control", dds::RobotPartition(2));
  EXPECT_TRUE(WithinTenSeconds([&] { return commands.EveryRobotMatched(); }));
}

TEST(RobotPartitions, ASampleForARobotWithoutAWriterIsRefused) {
  dds::Bus bus("partition-refusal", TestBus());
  dds::PerRobotWriters<msg::RobotCommandPubSubType> commands(bus, wire::kCommandTopic, "control", 3);
  msg::RobotCommand command;
  command.robot_id(3);
  EXPECT_THROW(commands.Write(command), std::out_of_range);
}

}  // namespace
}  // namespace caging
