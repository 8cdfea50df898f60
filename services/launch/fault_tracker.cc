#include "fault_tracker.h"

#include <algorithm>
#include <optional>

#include "replication/participant.h"
#include "wire.h"

namespace caging {

namespace {

constexpr double kForever = 1e300;

using replication::ParticipantId;
using replication::Role;

// The coordinator's member number, the environment replica's, of a name; 0 for another role.
std::uint32_t MemberOf(const std::string& participant, Role role) {
  const std::optional<ParticipantId> id = ParticipantId::Parse(participant);
  return id && id->role == role ? id->number : 0;
}

int RobotOf(const std::string& participant) {
  const std::optional<ParticipantId> id = ParticipantId::Parse(participant);
  return id ? id->robot() : -1;
}

bool Lists(const std::vector<int32_t>& robots, int robot) {
  return std::find(robots.begin(), robots.end(), robot) != robots.end();
}

}  // namespace

std::vector<size_t> FaultTracker::Due(double t) const {
  std::vector<size_t> due;
  for (size_t k = 0; k < planned_.size(); ++k) {
    if (!injected_[k] && planned_[k].at_s && *planned_[k].at_s <= t) due.push_back(k);
  }
  return due;
}

std::string FaultTracker::Leading(const std::string& participant) const {
  if (participant == "environment") return ParticipantId::Member(Role::kEnvironment, leading_environment_).Name();
  if (participant == "coordinator") return ParticipantId::Member(Role::kCoordinator, leading_coordinator_).Name();
  return participant;
}

void FaultTracker::Injected(size_t k, double t, const std::string& participant) {
  injected_[k] = true;
  const wire::FaultSpec& spec = planned_[k];
  FaultReport report;
  report.kind = spec.kind;
  report.participant = participant;
  report.detail = spec.text;
  report.injected_s = t;
  reports_.push_back(report);
  // A fault with a duration is over no sooner than it ends (lost samples come and go; a frozen process cannot be
  // back before it is continued), but for a delay and a runaway (spin): the kernel may end a runaway's process
  // first, and the restarted one is back before the window ends (wire::EnterScheduling).
  const bool late_counts = spec.kind == ParticipantFault::kDelay || wire::IsMeasurementFault(spec);
  const bool may_end_early = spec.kind == ParticipantFault::kDelay || spec.kind == ParticipantFault::kSpin;
  const double detect_before_s = spec.kind == ParticipantFault::kKill ? kForever : t + spec.duration_s + 5 * dt_s_;
  open_.push_back(Opened(reports_.size() - 1, participant, spec.robot, may_end_early ? t : t + spec.duration_s,
                         detect_before_s, late_counts));
}

void FaultTracker::Stopped(const std::string& participant, double t) {
  for (const Open& open : open_) {
    FaultReport& report = reports_[open.report];
    if (open.participant == participant && open.standby && report.kind == ParticipantFault::kFreeze &&
        !report.detected_s) {
      report.detected_s = std::max(t, report.injected_s);
    }
  }
}

void FaultTracker::Continued(const std::string& participant, double t) {
  for (auto it = open_.begin(); it != open_.end();) {
    FaultReport& report = reports_[it->report];
    if (it->participant == participant && it->standby && report.kind == ParticipantFault::kFreeze &&
        report.detected_s) {
      report.recovered_s = std::max(t, *report.detected_s);
      it = open_.erase(it);
    } else {
      ++it;
    }
  }
}

// The faults of a participant that now leads are seen on the wire from here on, as a leader's are.
void FaultTracker::Leads(const std::string& participant) {
  for (Open& open : open_) {
    if (open.participant == participant) open.standby = false;
  }
}

FaultTracker::Open FaultTracker::Opened(size_t report, const std::string& participant, int robot,
                                        double recover_after_s, double detect_before_s, bool late_counts) const {
  Open open{report, participant, robot, MemberOf(participant, Role::kCoordinator), recover_after_s, detect_before_s,
            late_counts};
  // One of a replicated role that does not lead now.
  const std::uint32_t replica = MemberOf(participant, Role::kEnvironment);
  open.standby = (open.coordinator_id != 0 && open.coordinator_id != leading_coordinator_) ||
                 (replica != 0 && replica != leading_environment_);
  return open;
}

void FaultTracker::Died(const std::string& participant, double t, const std::string& how) {
  // A planned kill of it explains the death, as does a runaway (spin) the kernel ended; otherwise it is a fault
  // nobody injected.
  for (const Open& open : open_) {
    const ParticipantFault kind = reports_[open.report].kind;
    if (open.participant == participant && (kind == ParticipantFault::kKill || kind == ParticipantFault::kSpin)) {
      if (open.standby && !reports_[open.report].detected_s) reports_[open.report].detected_s = t;
      return;
    }
  }
  // The death is its injection: the system has noticed it only when what crosses the wire says so (as for a
  // planned kill), a standby's only when the supervisor reaps it.
  FaultReport report;
  report.kind = ParticipantFault::kCrash;
  report.participant = participant;
  report.detail = how;
  report.injected_s = t;
  reports_.push_back(report);
  open_.push_back(Opened(reports_.size() - 1, participant, RobotOf(participant), t, kForever, false));
  if (open_.back().standby) reports_.back().detected_s = t;
}

void FaultTracker::Restarted(const std::string& participant, double t) {
  // A standby is over when it runs again; the others when the status says so.
  for (auto it = open_.begin(); it != open_.end(); ++it) {
    if (it->participant == participant && it->standby) {
      reports_[it->report].recovered_s = t;
      open_.erase(it);
      return;
    }
  }
}

bool FaultTracker::Affected(const Open& fault, const msg::StepStatus& s) const {
  if (fault.robot >= 0) {
    return Lists(s.missing_robots(), fault.robot) || (fault.late_counts && Lists(s.late_robots(), fault.robot));
  }
  if (MemberOf(fault.participant, Role::kEnvironment) != 0) return s.environment_missing();
  return false;
}

void FaultTracker::ObserveStatus(const msg::StepStatus& s, double t) {
  if (s.coordinator_id() != leading_coordinator_ && (s.coordinator_id() == 1 || s.coordinator_id() == 2)) {
    leading_coordinator_ = s.coordinator_id();
    Leads(ParticipantId::Member(Role::kCoordinator, leading_coordinator_).Name());
  }
  for (auto it = open_.begin(); it != open_.end();) {
    FaultReport& report = reports_[it->report];
    if (it->standby) {
      ++it;
      continue;
    }
    const bool coordinator = it->coordinator_id != 0;
    if (!report.detected_s) {
      const bool noticed = coordinator ? s.coordinator_id() != it->coordinator_id : Affected(*it, s);
      if (noticed && t <= it->detect_before_s) report.detected_s = t;
      if (!report.detected_s && t > it->detect_before_s) {  // never noticed: nothing to recover from either
        it = open_.erase(it);
        continue;
      }
      ++it;
      continue;
    }
    // Over once a status sent after it was noticed says so: one sent before (the recorder may take it in after the
    // sample that showed the fault, a takeover's measurement taken in before the coordinator's last status) is not.
    if (!s.held() && !Affected(*it, s) && t >= it->recover_after_s && t >= *report.detected_s) {
      report.recovered_s = t;
      it = open_.erase(it);
    } else {
      ++it;
    }
  }
}

void FaultTracker::ObserveRobotState(const msg::RobotState& state, double t) {
  if (!state.holding()) return;
  for (const Open& open : open_) {
    FaultReport& report = reports_[open.report];
    if (open.coordinator_id == 1 && !report.detected_s && t <= open.detect_before_s) report.detected_s = t;
  }
}

void FaultTracker::ObserveMeasurement(const msg::TeamMeasurement& measurement, double t) {
  if (measurement.replica() == leading_environment_) return;
  leading_environment_ = measurement.replica();
  Leads(ParticipantId::Member(Role::kEnvironment, leading_environment_).Name());
  // Another replica leads: the one that led before was noticed gone.
  for (const Open& open : open_) {
    FaultReport& report = reports_[open.report];
    const std::uint32_t replica = MemberOf(open.participant, Role::kEnvironment);
    if (replica != 0 && replica != leading_environment_ && !open.standby && !report.detected_s &&
        t <= open.detect_before_s) {
      report.detected_s = t;
    }
  }
}

}  // namespace caging
