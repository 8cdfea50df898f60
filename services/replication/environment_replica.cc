#include "environment_replica.h"

namespace caging::replication {

EnvironmentReplica::EnvironmentReplica(std::uint32_t replica, bool standby, double dt_s, Clock::time_point now)
    : replica_(replica), dt_s_(dt_s), leading_(!standby), leader_heard_(now) {}

EnvironmentReplica::State EnvironmentReplica::state() const {
  if (leading_) return State::kLeading;
  if (cut_off_) return State::kCutOff;
  return in_step_ >= kInStepPeriods ? State::kInStep : State::kComingInStep;
}

EnvironmentReplica::Heard EnvironmentReplica::HearReplica(const Lead& theirs, Clock::time_point now) {
  Heard heard = Heard::kIgnored;
  if (leading_ && Ahead(theirs, {term_, replica_})) {
    leading_ = false;
    heard = Heard::kSteppedBack;
  }
  if (!leading_ && theirs.term >= term_) {
    term_ = theirs.term;
    leader_heard_ = now;
    if (heard == Heard::kIgnored) heard = Heard::kKept;
  }
  return heard;
}

void EnvironmentReplica::RoundStarted(Clock::time_point now) {
  was_away_ = have_round_ && std::chrono::duration<double>(now - last_round_).count() > kAwayPeriods * dt_s_;
  have_round_ = true;
  last_round_ = now;
}

void EnvironmentReplica::InputsTaken(Clock::time_point now) {
  if (!was_away_) return;
  in_step_ = 0;
  leader_heard_ = now;
  was_away_ = false;
}

EnvironmentReplica::Decision EnvironmentReplica::LeadPeriod() {
  if (term_ == 0) term_ = 1;
  return Decision{Action::kMeasure};
}

EnvironmentReplica::Decision EnvironmentReplica::StandbyPeriod(const StandbyInputs& in, Clock::time_point now) {
  Decision d;
  if (in.have_leader && in.leaders_of_period) {
    cut_off_ = false;
    ++in_step_;
    // Taken: in the period before, held up past its boundary (wire::PeriodsBefore).
    d.action = in.taken ? Action::kNothing : Action::kFollow;
    return d;
  }
  if (!in.have_leader) return d;
  // Led from here, under a higher term, the object would be moved by the robots' last states alone, and would
  // outrank the leader the robots do reach once they are heard again. It is out of step until it has the leader's
  // object again, as after a stall of its own.
  d.entered_cut_off = in.hears_no_robot && !cut_off_;
  cut_off_ = in.hears_no_robot;
  if (cut_off_) {
    in_step_ = 0;
    return d;
  }
  // Not this period's in time: the object of this period from the leader's newest, advanced over the periods since
  // it was made. Unless the leader has been silent for long and this replica is not in step: then nobody has
  // measured since that newest, and while nobody measures the object stands still, as while an environment without
  // a standby is down (advanced, it would jump on in the log by all of those periods' motion at once).
  const bool in_step = in_step_ >= kInStepPeriods;
  d.silent_periods = std::chrono::duration<double>(now - leader_heard_).count() / dt_s_;
  d.leader_gone = !in_step && d.silent_periods >= kLeaderGonePeriods;
  d.periods = d.leader_gone ? 0 : in.periods_before;
  if (!in_step && !d.leader_gone) {
    // Not in step yet. The period before's (a leader late by up to a period, or this process) brings it on, so that
    // a standby can come in step with a late leader and then replace it; an older one starts it over.
    if (in.periods_before <= 1) {
      ++in_step_;
      d.action = Action::kCatchUp;
    } else {
      in_step_ = 0;
      d.action = Action::kStartOver;
    }
    return d;
  }
  leading_ = true;
  ++term_;
  ++takeovers_;
  d.action = Action::kTakeOver;
  return d;
}

const char* StateName(EnvironmentReplica::State state) {
  switch (state) {
    case EnvironmentReplica::State::kLeading: return "leading";
    case EnvironmentReplica::State::kComingInStep: return "coming in step";
    case EnvironmentReplica::State::kInStep: return "in step";
    case EnvironmentReplica::State::kCutOff: return "cut off";
  }
  return "unknown";
}

}  // namespace caging::replication
