#include "participant.h"

#include <limits>

#include "caging/mission/mission_types.h"

namespace caging::replication {

namespace {

constexpr Role kRoles[] = {Role::kRobot, Role::kEnvironment, Role::kCoordinator, Role::kRecorder, Role::kReplay};

// A decimal number without sign or leading zeros, that fits in 32 bits.
std::optional<std::uint32_t> Number(const std::string& text) {
  if (text.empty() || text.size() > 9 || (text.size() > 1 && text[0] == '0')) return std::nullopt;
  std::uint32_t value = 0;
  for (char c : text) {
    if (c < '0' || c > '9') return std::nullopt;
    value = value * 10 + static_cast<std::uint32_t>(c - '0');
  }
  return value;
}

}  // namespace

const char* RoleName(Role role) {
  switch (role) {
    case Role::kRobot: return "robot";
    case Role::kEnvironment: return "environment";
    case Role::kCoordinator: return "coordinator";
    case Role::kRecorder: return "recorder";
    case Role::kReplay: return "replay";
  }
  return "unknown";
}

std::optional<Role> RoleNamed(const std::string& name) {
  for (Role role : kRoles) {
    if (name == RoleName(role)) return role;
  }
  return std::nullopt;
}

std::optional<ParticipantId> ParticipantId::Parse(const std::string& name) {
  const size_t dash = name.find('-');
  const std::optional<Role> role = RoleNamed(name.substr(0, dash));
  if (!role) return std::nullopt;
  const bool numbered = dash != std::string::npos;
  const std::optional<std::uint32_t> number = numbered ? Number(name.substr(dash + 1)) : std::nullopt;
  if (numbered && !number) return std::nullopt;
  switch (*role) {
    case Role::kRobot: {
      const std::optional<int> robot = RobotNamed(name);
      if (!robot) return std::nullopt;
      return Robot(*robot);
    }
    case Role::kEnvironment:
    case Role::kCoordinator:
      if (!numbered) return Member(*role, 1);
      if (*number < 2) return std::nullopt;  // the first member goes by the role's name alone
      return Member(*role, *number);
    case Role::kRecorder:
    case Role::kReplay:
      if (numbered) return std::nullopt;
      return ParticipantId{*role, 0};
  }
  return std::nullopt;
}

std::string ParticipantId::Name() const {
  switch (role) {
    case Role::kRobot: return RobotName(static_cast<int>(number));
    case Role::kEnvironment:
    case Role::kCoordinator:
      return number <= 1 ? RoleName(role) : std::string(RoleName(role)) + "-" + std::to_string(number);
    case Role::kRecorder:
    case Role::kReplay: return RoleName(role);
  }
  return "unknown";
}

}  // namespace caging::replication
