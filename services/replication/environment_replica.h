// The leadership of one environment replica in a realtime mission, as a state machine over what it hears and when,
// the clock passed in: no transport, no physics. The node (services/environment) keeps the leader's measurement
// and the object; this decides, once per period, what the node does with them.
//
// The object's physics runs where the environment runs, so without a replica leading the object stands still. A
// standby takes the leading replica's object of every period as that one published it, and advances it as the
// leader does, publishing nothing. When the leader's object of a period has not come in time, a standby in step
// (kInStepPeriods periods in a row with the leader's object of the period, or of the period before) leads from that
// period on, under a term one higher; one not in step leads only once the leader has been silent for
// kLeaderGonePeriods. A replica that hears a leader ahead of itself (replication::Ahead) follows it. A standby that
// hears neither the leader nor any robot in a period is cut off (a partition, a stall of its own host): the leader's
// silence says nothing of the leader then, and it does not take over.
#pragma once

#include <chrono>
#include <cstdint>

#include "lead.h"

namespace caging::replication {

class EnvironmentReplica {
 public:
  using Clock = std::chrono::steady_clock;

  // A process whose rounds came more than this many periods apart was stopped or starved: what it holds is old. A
  // leader that was goes on (a host stall stops everyone alike); if a standby led meanwhile, its higher term makes
  // the readers ignore the old leader's samples until that one hears it and follows.
  static constexpr double kAwayPeriods = 2.5;
  // A standby leads only after this many periods in a row in step with the leader: a process just started (its
  // first periods are slow) would otherwise take a late object for a dead leader.
  static constexpr int kInStepPeriods = 10;
  // A standby not in step leads when no measurement of the leader has come for this many periods while it ran:
  // the leader died or froze while this one was coming in step (after its start, a stall, or a hand-back), and
  // without it nobody would measure again. A live leader publishes every period, and a process that was itself away
  // counts afresh.
  static constexpr int kLeaderGonePeriods = 2 * kInStepPeriods;

  enum class State {
    kLeading,       // measures and publishes every period
    kComingInStep,  // a standby, fewer than kInStepPeriods periods in a row in step with the leader
    kInStep,        // a standby that takes over as soon as the leader's object of a period does not come
    kCutOff,        // a standby that heard neither the leader nor a robot in its last period
  };

  // What the node does in a period. "Bring the object on by k" means: from the leader's newest measurement's
  // object (or on from where the node is, if it took that one and is not past it), advanced over k periods.
  enum class Action {
    kNothing,    // no leader heard yet, cut off, or the leader's object of this period already taken
    kMeasure,    // leading: measure, publish, advance the object
    kFollow,     // the leader's object of this period: take it, advance it, publish nothing
    kCatchUp,    // bring the object on by `periods`, measure and advance it, publish nothing (coming in step)
    kStartOver,  // bring the object on by `periods`; out of step again (an older object of the leader's)
    kTakeOver,   // bring the object on by `periods`, then lead: measure, publish, advance
  };
  struct Decision {
    Action action = Action::kNothing;
    int periods = 0;
    bool entered_cut_off = false;  // this period made it kCutOff
    bool leader_gone = false;      // kTakeOver of a standby not in step
    double silent_periods = 0;     // kTakeOver: how long the leader had been silent
  };

  // What a standby knows at the end of its wait for the leader's object of the period.
  struct StandbyInputs {
    bool have_leader = false;       // some measurement of the leader has come, ever
    bool leaders_of_period = false;  // the leader's newest is of this period, and came in time
    bool taken = false;             // the object was taken from the leader's newest already
    bool hears_no_robot = false;    // no robot's state came in this period
    int periods_before = 1;         // how many periods before this one the leader's newest is of
  };

  enum class Heard { kIgnored, kKept, kSteppedBack };

  EnvironmentReplica(std::uint32_t replica, bool standby, double dt_s, Clock::time_point now);

  State state() const;
  bool leading() const { return leading_; }
  std::uint32_t term() const { return term_; }
  std::uint32_t replica() const { return replica_; }
  long takeovers() const { return takeovers_; }

  // Another replica's measurement, of lead `theirs`: a leader ahead of this one is followed (kSteppedBack if this
  // one led). kKept: the node keeps it as the leader's newest; kIgnored: it is behind.
  Heard HearReplica(const Lead& theirs, Clock::time_point now);
  // At the top of every round, before the robots' states are waited for; and once they are in. A replica whose
  // rounds came more than kAwayPeriods apart holds an old object: it is in step again only after taking the
  // leader's anew, and the leader's silence is counted from now (what looked silent may only not have been taken
  // in yet).
  void RoundStarted(Clock::time_point now);
  void InputsTaken(Clock::time_point now);
  // The period of a leader (the first sets the term to 1): kMeasure.
  Decision LeadPeriod();
  // The period of a standby, once it waited for the leader's object of the period.
  Decision StandbyPeriod(const StandbyInputs& in, Clock::time_point now);

 private:
  std::uint32_t replica_;
  double dt_s_;
  bool leading_;
  std::uint32_t term_ = 0;     // of the leadership it follows or holds; 0 before any
  int in_step_ = 0;            // a standby's periods in a row with the leader's object
  bool cut_off_ = false;
  Clock::time_point leader_heard_;  // a standby's last new leader measurement (or its own return)
  bool have_round_ = false;
  Clock::time_point last_round_;
  bool was_away_ = false;
  long takeovers_ = 0;
};

const char* StateName(EnvironmentReplica::State state);

}  // namespace caging::replication
