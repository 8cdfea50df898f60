// Who a participant of a mission is: its role and its number, and the name it goes by on the wire, in logs, in
// --fault specs and in the launcher's process table. The name is made and read here only.
//
//   robot-K          a robot, K = 0 .. robots-1
//   environment      the environment's first replica; environment-K the K-th (K >= 2, a standby)
//   coordinator      the first coordinator; coordinator-K the K-th (K >= 2, a standby)
//   recorder         the launcher's recorder
//   replay           caging-replay
#pragma once

#include <cstdint>
#include <optional>
#include <string>

namespace caging::replication {

enum class Role { kRobot, kEnvironment, kCoordinator, kRecorder, kReplay };
// "robot", "environment", "coordinator", "recorder", "replay": as Announce.role carries it.
const char* RoleName(Role role);
std::optional<Role> RoleNamed(const std::string& name);

struct ParticipantId {
  Role role = Role::kRobot;
  // A robot's id (from 0); a replicated role's member number (from 1); 0 for the others.
  std::uint32_t number = 0;

  static ParticipantId Robot(int id) { return {Role::kRobot, static_cast<std::uint32_t>(id)}; }
  static ParticipantId Member(Role role, std::uint32_t member) { return {role, member}; }
  // The id a name stands for, if it is one (no sign, no leading zeros, no "-1" for a first member).
  static std::optional<ParticipantId> Parse(const std::string& name);

  std::string Name() const;
  bool replicated() const { return role == Role::kEnvironment || role == Role::kCoordinator; }
  // The robot's id, or -1 for another role.
  int robot() const { return role == Role::kRobot ? static_cast<int>(number) : -1; }
  bool operator==(const ParticipantId& other) const { return role == other.role && number == other.number; }
  bool operator!=(const ParticipantId& other) const { return !(*this == other); }
};

}  // namespace caging::replication
