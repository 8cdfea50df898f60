// The messages of the distributed system (idl/caging/messages.idl) and the core's types: the topics, the
// conversions both ways, the checks a received sample passes before anything acts on it, and who leads as each
// message says. Every double is copied as it is, so what a node computes from received data is what caging-sim
// computes from memory. No transport here: the nodes, the Fast DDS processes and the in-process transport share it.
#pragma once

#include <chrono>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "caging/messages.h"
#include "caging/mission/mission_types.h"
#include "caging/model/obstacles.h"
#include "caging/model/team_state.h"
#include "caging/scene/scene.h"
#include "replication/lead.h"

namespace caging::wire {

// Topic names.
inline const char* kAnnounceTopic = "caging/announce";
inline const char* kRobotStateTopic = "caging/robot_state";
inline const char* kEnvironmentTopic = "caging/environment";
inline const char* kCommandTopic = "caging/command";
inline const char* kStatusTopic = "caging/status";
inline const char* kMissionEndTopic = "caging/mission_end";
inline const char* kFaultTopic = "caging/fault";

// The largest scene the messages carry (their sequence bounds).
constexpr int kMaxRobots = 256;
constexpr int kMaxObstacles = 64;
// Robots times obstacles: one TeamMeasurement carries every robot's proximity to every obstacle.
constexpr int kMaxProximities = 1024;

// The steady clock of this host in nanoseconds: what messages are stamped with (latency, and the order of a
// robot's states across replicas).
std::uint64_t NowNs();

// How the processes keep time: lockstep (a period runs when its inputs are in: deterministic, as fast as the
// machine allows) or realtime (every process on its own wall-clock timer at the scene's dt, using the latest data).
enum class Mode { kLockstep, kRealtime };
Mode ParseMode(const std::string& text);  // throws UsageError

// Conversions.
// Stamped `stamp_ns` (NowNs() of the sender's host).
msg::RobotState ToMessage(int robot, std::uint64_t tick, const TeamState& team, const Eigen::Vector3d& applied,
                          std::uint64_t stamp_ns);
void FromMessage(const msg::RobotState& m, TeamState* team);
// The environment's measurement of period `tick`: `states` robot i's at i.
msg::TeamMeasurement ToMessage(std::uint64_t tick, const std::vector<msg::RobotState>& states, const ObjectState& object,
                               const ProximityTable& table, const Eigen::VectorXd& contact_force, std::uint32_t replica,
                               std::uint32_t term, std::uint64_t stamp_ns);
// The same into `m`, whose sequences keep their storage (a period's measurement allocates nothing).
void ToMessage(std::uint64_t tick, const std::vector<msg::RobotState>& states, const ObjectState& object,
               const ProximityTable& table, const Eigen::VectorXd& contact_force, std::uint32_t replica,
               std::uint32_t term, std::uint64_t stamp_ns, msg::TeamMeasurement* m);
// The whole team's proximities and contact forces (the table sized for the scene; the message checked first).
void FromMessage(const msg::TeamMeasurement& m, ProximityTable* table, Eigen::VectorXd* contact_force);
// The object and every robot's contact force, into a measurement or a command (which passes them on).
template <class Sample>
void SetWorld(const ObjectState& object, const Eigen::VectorXd& contact_force, Sample* m) {
  m->object_position({object.position.x(), object.position.y()});
  m->object_velocity({object.velocity.x(), object.velocity.y()});
  m->contact_force().clear();
  for (Eigen::Index i = 0; i < contact_force.size() / 3; ++i) {
    m->contact_force().push_back(contact_force(3 * i));
    m->contact_force().push_back(contact_force(3 * i + 1));
  }
}
// Robot i's contact force, of a measurement or a command (the message checked first).
template <class Sample>
Eigen::Vector2d ContactForceOn(const Sample& m, int robot) {
  return Eigen::Vector2d(m.contact_force()[2 * robot], m.contact_force()[2 * robot + 1]);
}
template <class Sample>
ObjectState ObjectOf(const Sample& m) {
  return ObjectState{Eigen::Vector2d(m.object_position()[0], m.object_position()[1]),
                     Eigen::Vector2d(m.object_velocity()[0], m.object_velocity()[1])};
}
// Who leads among the replicas of one role (replication/lead.h), as each message says.
using replication::Ahead;
using replication::Lead;
using replication::LeadFilter;
inline Lead LeadOf(const msg::TeamCommand& c) { return {c.coordinator_term(), c.coordinator_id()}; }
inline Lead LeadOf(const msg::StepStatus& s) { return {s.coordinator_term(), s.coordinator_id()}; }
inline Lead LeadOf(const msg::TeamMeasurement& m) { return {m.term(), m.replica()}; }
inline Lead LeadOf(const msg::MissionEnd& e) { return {e.coordinator_term(), e.coordinator_id()}; }
// The coordinator a robot follows, as its state says (term 0: none yet).
inline Lead LeadOf(const msg::RobotState& s) { return {s.coordinator_term(), s.coordinator_id()}; }

// How many periods before the one a standby environment replica is in the leader's measurement `m` is of, told by
// the robot states it was made from: the fewest, over the robots that have reported in this period (`reported[i]`),
// of robot i's periods from its state in `m` to the one the standby holds (`newest[i]`), by the robot's own stamps
// (one clock, whichever host the replicas run on). 0: of this period. None when no robot has reported in it:
// nothing tells the periods apart then.
//
// The standby takes the leader's object from its measurement of this period only. One of the period before, come
// late, taken for this period's would hold the object a period behind from then on (in every next period the
// leader's measurement of the one before is in when it looks), and on taking over it would set the object back by
// a period's motion, 6 mm at 0.6 m/s, into the robots pushing it. A standby held up past a period's boundary takes
// in the next period's states and measurement before it turns to that period: it took this period's already.
std::optional<int> PeriodsBefore(const msg::TeamMeasurement& m, const std::vector<msg::RobotState>& newest,
                                 const std::vector<bool>& reported, double dt_s);

// The control part of a record, the phase the period's decision leads to (`next`), the parking slots and entry
// times.
msg::StepStatus ToStatus(std::uint64_t tick, const Lead& coordinator, const StepRecord& record, PhaseId next,
                         const MissionOutcome& outcome);
// The same into `m`, whose sequences keep their storage; the health fields (missing and late robots) cleared.
void ToStatus(std::uint64_t tick, const Lead& coordinator, const StepRecord& record, PhaseId next,
              const MissionOutcome& outcome, msg::StepStatus* m);
void FromStatus(const msg::StepStatus& m, StepRecord* record);
// The mission as the status's period left it, before that period is closed: its step, the phase it ran, the entry
// times and parking slots. The period's decision is the status's next_phase (MissionControl::ResumeWithinPeriod).
MissionOutcome OutcomeFromStatus(const msg::StepStatus& m, AgentKind agent, std::uint64_t seed, double dt_s);

// Whether every number a process would act on is finite.
bool IsFinite(const msg::RobotState& state);
// Why a team's sample cannot be used by a scene of `robots` robots and `obstacles` obstacles ("not finite", "for a
// team of another size", "robot states out of order"), or nullptr when it can.
const char* WhatIsWrong(const msg::TeamCommand& command, int robots);
const char* WhatIsWrong(const msg::TeamMeasurement& measurement, int robots, int obstacles);

}  // namespace caging::wire
