// The one grammar every fault a user names is written in: caging-experiment's failure models, caging-launch
// --fault and caging-fault.
//
//   KIND:TARGET[@T][+DURATION][=VALUE][,KEY=VALUE]...
//
//   kill:robot-1@30            kill -9 robot-1's process at mission time 30 s
//   freeze:environment@25+2    SIGSTOP the process at 25 s, SIGCONT 2 s later
//   delay:robot-2@20+5=0.03    for 5 s from 20 s, every sample robot-2 publishes is held back 0.03 s
//   spin:robot-1@30+5          from 30 s, robot-1's loop runs on for 5 s without blocking (a runaway)
//   drop:robot-0@20+10=0.5     for 10 s, each of robot-0's states is lost with probability 0.5 to the deciding
//                              part (the last one received is used again)
//   stale:robot-0@20+3         for 3 s, the deciding part sees robot-0's state stuck at its value at 20 s
//   spurious:robots@14+10=0.1,sigma_xy=0.05,sigma_theta=0.05
//                              for 10 s, with probability 0.1 per robot and period, every robot's pose is seen
//                              off by Gaussian errors of those standard deviations (m, rad)
//
// kill, freeze, delay and spin are done to a participant's process (robot-K, environment, coordinator, and the
// standbys environment-2, coordinator-2); drop, stale and spurious to what the deciding part sees of a robot's
// state (robot-K, or robots: every one). Which kinds and targets a tool takes, and whether @T is required, is the
// tool's (docs/faults.md, docs/experiment.md); the grammar and each kind's values are checked here.
#pragma once

#include <optional>
#include <stdexcept>
#include <string>

#include "caging/mission/mission_types.h"

namespace caging {

class FaultSpecError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

struct FaultSpec {
  std::string text;  // as given
  ParticipantFault kind = ParticipantFault::kKill;  // never kCrash: nobody injects that
  std::string target;
  std::optional<double> at_s;
  double duration_s = 0;  // 0 for kill, > 0 for every other kind
  double value = 0;       // delay: seconds; drop, spurious: the probability; else 0
  double sigma_xy_m = 0, sigma_theta_rad = 0;  // spurious
};

// Throws FaultSpecError naming the spec and what is wrong with it: an unknown kind, a malformed or negative
// number, a duration or value a kind needs missing or one it does not take given, a probability outside (0, 1], a
// measurement fault's target not robot-K or robots.
FaultSpec ParseFaultSpec(const std::string& text);

// drop, stale and spurious: done to what the deciding part sees of a robot, not to a process.
bool IsMeasurementFault(ParticipantFault kind);
// The robot a measurement fault's target names: K of robot-K, -1 for robots; none for another target.
std::optional<int> MeasuredRobot(const std::string& target);

// A number as the grammar writes it: the shortest decimal that reads back to the same double.
std::string FaultNumber(double value);

}  // namespace caging
