// Participant names made and read in one place (replication/participant.h): every name a mission uses reads back to
// its id, and what is not a name is refused rather than read by offsets.
#include "replication/participant.h"

#include <gtest/gtest.h>

namespace caging::replication {
namespace {

TEST(ParticipantId, EveryNameOfAMissionReadsBackToItsId) {
  const ParticipantId ids[] = {ParticipantId::Robot(0),
                               ParticipantId::Robot(11),
                               ParticipantId::Member(Role::kEnvironment, 1),
                               ParticipantId::Member(Role::kEnvironment, 2),
                               ParticipantId::Member(Role::kCoordinator, 1),
                               ParticipantId::Member(Role::kCoordinator, 9),
                               {Role::kRecorder, 0},
                               {Role::kReplay, 0}};
  for (const ParticipantId& id : ids) {
    const std::optional<ParticipantId> parsed = ParticipantId::Parse(id.Name());
    ASSERT_TRUE(parsed) << id.Name();
    EXPECT_TRUE(*parsed == id) << id.Name();
  }
}

TEST(ParticipantId, TheFirstMemberHasTheRolesNameAndTheOthersTheirNumber) {
  EXPECT_EQ(ParticipantId::Member(Role::kEnvironment, 1).Name(), "environment");
  EXPECT_EQ(ParticipantId::Member(Role::kEnvironment, 2).Name(), "environment-2");
  EXPECT_EQ(ParticipantId::Member(Role::kCoordinator, 2).Name(), "coordinator-2");
  EXPECT_EQ(ParticipantId::Robot(3).Name(), "robot-3");
  EXPECT_EQ(ParticipantId::Robot(3).robot(), 3);
  EXPECT_EQ(ParticipantId::Member(Role::kCoordinator, 2).robot(), -1);
  EXPECT_TRUE(ParticipantId::Member(Role::kCoordinator, 2).replicated());
  EXPECT_FALSE(ParticipantId::Robot(0).replicated());
}

TEST(ParticipantId, WhatIsNotANameIsRefused) {
  for (const char* name : {"", "robot", "robot-", "robot-x", "robot--1", "robot-01", "robot-1a", "robot-1234567890",
                           "environment-1", "environment-0", "coordinator-", "recorder-2", "replay-1", "monitor",
                           "Robot-1", " robot-1", "robot-1 "}) {
    EXPECT_FALSE(ParticipantId::Parse(name)) << "'" << name << "'";
  }
}

TEST(ParticipantId, RolesAreNamedAsAnnouncementsCarryThem) {
  for (Role role : {Role::kRobot, Role::kEnvironment, Role::kCoordinator, Role::kRecorder, Role::kReplay}) {
    ASSERT_TRUE(RoleNamed(RoleName(role)));
    EXPECT_EQ(*RoleNamed(RoleName(role)), role);
  }
  EXPECT_STREQ(RoleName(Role::kRobot), "robot");
  EXPECT_FALSE(RoleNamed("robots"));
}

}  // namespace
}  // namespace caging::replication
