// Faults a user injects into a running distributed mission (caging-launch --fault, caging-fault), as text:
//
//   KIND:PARTICIPANT[@T][+DURATION][=VALUE]
//
//   kill:robot-1@30            kill -9 robot-1's process at mission time 30 s
//   freeze:environment@25+2    SIGSTOP it at 25 s, SIGCONT 2 s later
//   delay:robot-2@20+5=0.03    for 5 s from 20 s, every sample robot-2 publishes is held back 0.03 s
//   drop:robot-0@20+10=0.5     for 10 s, the coordinator loses each of robot-0's states with probability 0.5
//   stale:robot-0@20+3         for 3 s, the coordinator sees robot-0's state frozen at its value at 20 s
//   spin:robot-1@30+5          from 30 s, robot-1's loop runs on for 5 s without blocking (a runaway; at a realtime
//                              priority the kernel ends the process first: wire::EnterScheduling)
//
// Participants: robot-K, environment, coordinator, and with --standby the hot standbys coordinator-2 and
// environment-2. Drop and stale name the robot
// whose measurements are lost; the coordinators apply them.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "caging/messagesPubSubTypes.h"
#include "caging/mission/mission_types.h"

namespace caging::wire {

struct FaultSpec {
  std::string text;  // as given
  ParticipantFault kind = ParticipantFault::kKill;  // never kCrash: nobody injects that
  std::string participant;
  std::optional<double> at_s;
  double duration_s = 0;
  double value = 0;
  int robot = -1;  // the robot of a robot participant
};

// Throws UsageError naming the spec and what is wrong with it.
FaultSpec ParseFaultSpec(const std::string& text, int robots, bool standby);
// Whether the fault is done with signals (kill, freeze) rather than by the participant itself.
bool IsSignalFault(const FaultSpec& fault);
// Whether it is done to a robot's measurements (drop, stale), by the coordinators that receive them.
bool IsMeasurementFault(ParticipantFault kind);
bool IsMeasurementFault(const FaultSpec& fault);
// Whom the fault command of a fault that is not a signal goes to: the participant itself (delay, spin), or the
// coordinators, which apply drop and stale to what they see.
std::vector<std::string> CommandAddressees(const FaultSpec& fault);
// The command the participant applies (delay, spin), or the coordinators (drop, stale; `to` names which).
msg::FaultCommand ToCommand(const FaultSpec& fault, const std::string& to, unsigned long long seed);

}  // namespace caging::wire
