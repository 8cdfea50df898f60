#include "faults.h"

#include <cmath>
#include <cstdlib>

#include "caging/io/command_line.h"
#include "replication/participant.h"

namespace caging::wire {

namespace {

double Number(const std::string& spec, const std::string& what, const std::string& text) {
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  if (text.empty() || *end != '\0' || !std::isfinite(v) || v < 0) {
    throw UsageError("--fault " + spec + ": " + what + " must be a non-negative number, got '" + text + "'");
  }
  return v;
}

}  // namespace

FaultSpec ParseFaultSpec(const std::string& text, int robots, bool standby) {
  FaultSpec f;
  f.text = text;
  const size_t colon = text.find(':');
  if (colon == std::string::npos) throw UsageError("--fault " + text + ": expected KIND:PARTICIPANT[@T][+DURATION][=VALUE]");
  const std::string kind = text.substr(0, colon);
  const std::optional<ParticipantFault> named = ParticipantFaultNamed(kind);
  if (!named || *named == ParticipantFault::kCrash) {
    throw UsageError("--fault " + text + ": unknown kind '" + kind + "' (kill, freeze, delay, drop, stale, spin)");
  }
  f.kind = *named;
  using K = ParticipantFault;
  std::string rest = text.substr(colon + 1);
  auto take = [&](char mark) -> std::optional<std::string> {
    const size_t at = rest.find(mark);
    if (at == std::string::npos) return std::nullopt;
    std::string tail = rest.substr(at + 1);
    rest = rest.substr(0, at);
    return tail;
  };
  // Right to left: =VALUE, +DURATION, @T.
  const auto value = take('=');
  const auto duration = take('+');
  const auto at = take('@');
  f.participant = rest;
  using replication::ParticipantId;
  const std::optional<ParticipantId> id = ParticipantId::Parse(f.participant);
  // The participants a launch has: the robots, and of each replicated role the first, and with --standby a second.
  if (!id || !(id->role == replication::Role::kRobot || (id->replicated() && id->number <= 2))) {
    throw UsageError("--fault " + text + ": unknown participant '" + f.participant +
                     "' (robot-K, environment, coordinator, and with --standby coordinator-2, environment-2)");
  }
  if (id->role == replication::Role::kRobot && id->robot() >= robots) {
    throw UsageError("--fault " + text + ": the scene has robots robot-0..robot-" + std::to_string(robots - 1));
  }
  if (id->replicated() && id->number == 2 && !standby) {
    throw UsageError("--fault " + text + ": there is no " + f.participant + " without --standby");
  }
  f.robot = id->robot();
  if (at) f.at_s = Number(text, "the time", *at);
  if (duration) f.duration_s = Number(text, "the duration", *duration);
  if (value) f.value = Number(text, "the value", *value);
  const bool timed = f.kind != K::kKill;
  if (timed && !(f.duration_s > 0)) throw UsageError("--fault " + text + ": " + kind + " needs +DURATION > 0");
  if (!timed && duration) throw UsageError("--fault " + text + ": kill takes no duration");
  if (IsMeasurementFault(f) && f.robot < 0) {
    throw UsageError("--fault " + text + ": " + kind + " names the robot whose states are lost (robot-K)");
  }
  if (f.kind == K::kDelay && !(f.value > 0)) throw UsageError("--fault " + text + ": delay needs =SECONDS > 0");
  if (f.kind == K::kDrop && !(f.value > 0 && f.value <= 1)) {
    throw UsageError("--fault " + text + ": drop needs =PROBABILITY in (0, 1]");
  }
  if (f.kind != K::kDelay && f.kind != K::kDrop && value) {
    throw UsageError("--fault " + text + ": " + kind + " takes no =VALUE");
  }
  return f;
}

bool IsSignalFault(const FaultSpec& fault) {
  return fault.kind == ParticipantFault::kKill || fault.kind == ParticipantFault::kFreeze;
}

bool IsMeasurementFault(ParticipantFault kind) {
  return kind == ParticipantFault::kDrop || kind == ParticipantFault::kStale;
}

bool IsMeasurementFault(const FaultSpec& fault) { return IsMeasurementFault(fault.kind); }

std::vector<std::string> CommandAddressees(const FaultSpec& fault) {
  using replication::ParticipantId;
  using replication::Role;
  if (IsMeasurementFault(fault)) {
    return {ParticipantId::Member(Role::kCoordinator, 1).Name(), ParticipantId::Member(Role::kCoordinator, 2).Name()};
  }
  return {fault.participant};
}

msg::FaultCommand ToCommand(const FaultSpec& fault, const std::string& to, unsigned long long seed) {
  msg::FaultCommand c;
  c.participant(to);
  c.kind(ParticipantFaultName(fault.kind));
  c.robot(fault.robot);
  c.duration_s(fault.duration_s);
  c.value(fault.value);
  c.seed(seed);
  return c;
}

}  // namespace caging::wire
