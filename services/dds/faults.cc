#include "faults.h"

#include "caging/io/command_line.h"
#include "replication/participant.h"

namespace caging::wire {

FaultSpec ParseFaultSpec(const std::string& text, int robots, bool standby) {
  FaultSpec f;
  try {
    static_cast<caging::FaultSpec&>(f) = caging::ParseFaultSpec(text);
  } catch (const FaultSpecError& e) {
    throw UsageError(std::string("--fault: ") + e.what());
  }
  const auto fail = [&](const std::string& what) { return UsageError("--fault " + text + ": " + what); };
  f.participant = f.target;
  if (f.kind == ParticipantFault::kSpurious) throw fail("spurious readings are caging-experiment's");
  if (IsMeasurementFault(f) && f.target == "robots") {
    throw fail(std::string(ParticipantFaultName(f.kind)) + " names one robot, robot-K (every robot's states at once "
               "are caging-experiment's)");
  }
  using replication::ParticipantId;
  const std::optional<ParticipantId> id = ParticipantId::Parse(f.participant);
  // The participants a launch has: the robots, and of each replicated role the first, and with --standby a second.
  if (!id || !(id->role == replication::Role::kRobot || (id->replicated() && id->number <= 2))) {
    throw fail("unknown participant '" + f.participant +
               "' (robot-K, environment, coordinator, and with --standby coordinator-2, environment-2)");
  }
  if (id->role == replication::Role::kRobot && id->robot() >= robots) {
    throw fail("the scene has robots robot-0..robot-" + std::to_string(robots - 1));
  }
  if (id->replicated() && id->number == 2 && !standby) throw fail("there is no " + f.participant + " without --standby");
  f.robot = id->robot();
  return f;
}

bool IsSignalFault(const FaultSpec& fault) {
  return fault.kind == ParticipantFault::kKill || fault.kind == ParticipantFault::kFreeze;
}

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
