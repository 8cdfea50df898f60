// The faults of a supervised mission: when each is due, and when the system noticed it and got over it, read from
// what crosses the wire (the coordinator's status, the robots' states, the environment's object), so that the
// summary tells what the system did, not what the launcher intended.
//
// Detected: a robot kill or freeze at the first status listing the robot missing, a delay or lost samples (delay,
// drop, stale) at the first listing it missing or late (a sample late by chance on a busy host is not a freeze);
// a fault of the leading environment at the first object from another replica (a standby took over) or the first
// status listing the environment missing; a coordinator fault at the first robot state holding a safe stop, or
// the first status of another coordinator. Recovered: at the first status after that which was not held and lists
// the participant neither missing nor late (for drop and stale, not before their window ends). A stale state (a
// stuck sensor that keeps sending) is noticed by the coordinator's StuckMeasurementCheck, which lists the robot
// late. A death nobody injected
// (kind crash) is injected when the supervisor reaps it and detected and recovered as a kill is. A standby's death
// (coordinator-2, or an environment replica that was not leading) is detected when the supervisor reaps it, and is
// over when it runs again. A standby's freeze is detected when the kernel tells the supervisor it stopped, and
// over when it is continued; a standby publishes nothing, so a delay of one shows only once it leads: a standby that
// takes over becomes a leader for its open faults, detected and recovered from the wire from then on. Faults named
// "environment" or "coordinator" are done to the one leading at the time. Every report has injected_s <=
// detected_s < recovered_s.
#pragma once

#include <string>
#include <vector>

#include "caging/messagesPubSubTypes.h"
#include "caging/mission/mission_types.h"
#include "faults.h"

namespace caging {

class FaultTracker {
 public:
  // dt_s: the control period; a timed fault noticed more than five periods after its window counts as undetected.
  FaultTracker(std::vector<wire::FaultSpec> planned, double dt_s) : planned_(std::move(planned)), dt_s_(dt_s) {}

  // The planned faults due at mission time t that were not injected yet, by index.
  std::vector<size_t> Due(double t) const;
  const wire::FaultSpec& planned(size_t k) const { return planned_[k]; }
  // The participant a fault names, as the one leading now: "environment" is the leading environment replica's
  // name and "coordinator" the leading coordinator's (after a takeover, those that took over); others as named.
  std::string Leading(const std::string& participant) const;
  // Fault k was done to `participant` (planned(k).participant, resolved by Leading).
  void Injected(size_t k, double t, const std::string& participant);
  // A process that died without a planned kill (or was killed by one) and is restarted; `how`, as the launcher
  // says it ("robot-1 exited with code 3"), is the detail of a death nobody planned.
  void Died(const std::string& participant, double t, const std::string& how);
  void Restarted(const std::string& participant, double t);
  // The supervisor heard from the kernel that a process stopped (SIGSTOP) or continued: how a standby's freeze,
  // which nothing on the wire shows, is detected and is over.
  void Stopped(const std::string& participant, double t);
  void Continued(const std::string& participant, double t);

  void ObserveStatus(const msg::StepStatus& status, double t);
  void ObserveRobotState(const msg::RobotState& state, double t);
  // The leading environment replica's measurements only (wire::LeadFilter).
  void ObserveMeasurement(const msg::TeamMeasurement& measurement, double t);

  const std::vector<FaultReport>& reports() const { return reports_; }

 private:
  struct Open {
    size_t report;
    std::string participant;
    int robot;
    std::uint32_t coordinator_id;  // of a coordinator fault: whose status does not count as recovery by another
    double recover_after_s = 0;    // not over before this: the end of its window, for a fault that has one
    double detect_before_s = 0;    // after that, what looks like it is something else (a late sample on a busy host)
    bool late_counts = false;      // a delay or lost samples show as late; a dead or frozen robot only as missing
    bool standby = false;          // a participant that was not leading: only its death is seen, by the supervisor
  };
  Open Opened(size_t report, const std::string& participant, int robot, double recover_after_s,
              double detect_before_s, bool late_counts) const;
  bool Affected(const Open& fault, const msg::StepStatus& status) const;
  void Leads(const std::string& participant);

  std::vector<wire::FaultSpec> planned_;
  double dt_s_;
  std::vector<bool> injected_ = std::vector<bool>(planned_.size(), false);
  std::vector<FaultReport> reports_;
  std::vector<Open> open_;
  std::uint32_t leading_environment_ = 1;  // the replica whose measurements are of the highest term
  std::uint32_t leading_coordinator_ = 1;  // the coordinator whose statuses come
};

}  // namespace caging
