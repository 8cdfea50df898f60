// The id filter (services/dds/id_filter.h) on real participants: a reader of robot 2's commands gets robot 2's and
// nothing else, an unfiltered reader gets all; a malformed filter is refused. The processes' own use of it is
// checked by the lockstep mission (no robot takes another's samples).
#include <gtest/gtest.h>

#include <chrono>

#include "bus.h"
#include "id_filter.h"
#include "wire.h"

namespace caging {
namespace {

dds::BusOptions TestBus() {
  dds::BusOptions options;
  options.domain = 73;
  options.profiles_file = dds::DefaultProfilesFile();
  return options;
}

TEST(IdFilter, ReadsTheLeadingIdInEitherByteOrder) {
  const unsigned char little[] = {0x00, 0x01, 0x00, 0x00, 0x07, 0x01, 0x00, 0x00};
  const unsigned char big[] = {0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x01, 0x07};
  std::uint32_t id = 0;
  ASSERT_TRUE(dds::ReadLeadingId(little, sizeof little, &id));
  EXPECT_EQ(id, 263u);
  ASSERT_TRUE(dds::ReadLeadingId(big, sizeof big, &id));
  EXPECT_EQ(id, 263u);
  EXPECT_FALSE(dds::ReadLeadingId(little, 7, &id)) << "a payload too short to hold an id";
}

TEST(IdFilter, AFilteredReaderGetsOnlyItsRobotsSamples) {
  dds::Bus bus_a("id-filter-writer", TestBus());
  dds::Bus bus_b("id-filter-readers", TestBus());
  dds::Reader<msg::RobotCommandPubSubType> robot_2(bus_b, wire::kCommandTopic, "control",
                                                   dds::OnlyRobot<msg::RobotCommandPubSubType>(2));
  dds::Reader<msg::RobotCommandPubSubType> everything(bus_b, wire::kCommandTopic, "control");
  dds::Writer<msg::RobotCommandPubSubType> commands(bus_a, wire::kCommandTopic, "control");
  ASSERT_TRUE(bus_b.WaitUntil([&] { return commands.matched() == 2; }, std::chrono::seconds(10)));
  for (std::uint32_t tick = 0; tick < 3; ++tick) {
    for (std::uint32_t robot = 0; robot < 5; ++robot) {
      msg::RobotCommand command;
      command.robot_id(robot);
      command.tick(tick);
      ASSERT_TRUE(commands.Write(command));
    }
  }
  ASSERT_TRUE(bus_b.WaitUntil([&] { return everything.queue().size() == 15; }, std::chrono::seconds(10)));
  std::lock_guard<std::mutex> lock(bus_b.mutex());
  ASSERT_EQ(robot_2.queue().size(), 3u);
  for (std::uint64_t tick = 0; tick < 3; ++tick) {
    EXPECT_EQ(robot_2.queue()[tick].robot_id(), 2u);
    EXPECT_EQ(robot_2.queue()[tick].tick(), tick);
  }
}

TEST(IdFilter, RefusesAnExpressionItCannotEvaluate) {
  dds::Bus bus("id-filter-refusal", TestBus());
  for (const dds::IdFilter& bad : {dds::IdFilter{"robot_id > %0", {"1"}}, dds::IdFilter{"robot_id = %0", {"one"}},
                                   dds::IdFilter{"robot_id = %0", {}}, dds::IdFilter{"= %0", {"1"}}}) {
    EXPECT_THROW(dds::Reader<msg::RobotCommandPubSubType>(bus, wire::kCommandTopic, "control", bad), dds::DdsError)
        << bad.expression;
  }
}

}  // namespace
}  // namespace caging
