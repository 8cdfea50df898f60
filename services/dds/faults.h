// The faults a user injects into a running distributed mission (caging-launch --fault, caging-fault): specs of the
// one fault grammar (caging/mission/fault_spec.h), whose target is a participant of the mission: robot-K,
// environment, coordinator, and with --standby the hot standbys coordinator-2 and environment-2. Drop and stale name
// the robot whose states are lost or stuck, one robot; the coordinators apply them. Spurious readings, and faults of
// every robot's states at once, are caging-experiment's.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "caging/messagesPubSubTypes.h"
#include "caging/mission/fault_spec.h"

namespace caging::wire {

struct FaultSpec : caging::FaultSpec {
  std::string participant;  // whom it is done to: the target, or, once injected, the replica leading then
  int robot = -1;           // the robot of a robot participant
};

// Throws UsageError naming the spec and what is wrong with it.
FaultSpec ParseFaultSpec(const std::string& text, int robots, bool standby);
// Whether the fault is done with signals (kill, freeze) rather than by the participant itself.
bool IsSignalFault(const FaultSpec& fault);
// Whether it is done to a robot's measurements (drop, stale), by the coordinators that receive them.
inline bool IsMeasurementFault(const FaultSpec& fault) { return caging::IsMeasurementFault(fault.kind); }
// Whom the fault command of a fault that is not a signal goes to: the participant itself (delay, spin), or the
// coordinators, which apply drop and stale to what they see.
std::vector<std::string> CommandAddressees(const FaultSpec& fault);
// The command the participant applies (delay, spin), or the coordinators (drop, stale; `to` names which).
msg::FaultCommand ToCommand(const FaultSpec& fault, const std::string& to, unsigned long long seed);

}  // namespace caging::wire
