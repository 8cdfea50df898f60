// The leadership of one coordinator in a realtime mission, as a state machine over the other coordinators'
// statuses, the environment's measurements and the time, the clock passed in: no transport, no mission. The node
// (services/coordinator) keeps the leader's newest status and the mission; this says whom the node follows, when it
// takes over and when it steps back.
//
// A hot standby follows the leading coordinator's status and takes over, in the same phase and with the mission's
// clock, when that has been silent for more than kSilentPeriods. It leads under a term one higher than the
// leader's: a coordinator that hears one ahead of itself (replication::Ahead) steps back to standby, and the robots
// follow the one ahead, so that a leader that was only stalled and comes back is never obeyed beside the one that
// replaced it. A standby that hears the leader fall silent but does not hear the robots either is cut off (a
// partition, a stall of its own host): it does not take over. Silence is counted from the end of this process's own
// last stall: a process that was held up may only not have taken in what came.
#pragma once

#include <chrono>
#include <cstdint>
#include <optional>

#include "lead.h"

namespace caging::replication {

class CoordinatorLeadership {
 public:
  using Clock = std::chrono::steady_clock;

  // A leader, or the environment, silent for more than this many periods is missing: inputs come on the period
  // boundaries, so one that stops is noticed in the fourth or fifth period after its last sample (with a period to
  // spare for a slow host).
  static constexpr int kSilentPeriods = 3;
  // Iterations of this process more than this many periods apart: it was held up (descheduled on a busy host, or
  // the whole host stopped).
  static constexpr int kStallPeriods = 2;

  enum class State {
    kLeading,    // controls the mission
    kFollowing,  // a standby: another coordinator leads
    kCutOff,     // a standby that hears neither the leader nor the robots
    kEnded,      // a standby whose leader ended the mission
  };

  // What a status of another coordinator was.
  enum class Heard {
    kBehind,       // behind the coordinator followed: says nothing of whether that one is alive
    kEnd,          // the leader ended the mission
    kHeard,        // the leader is alive; its newest status is still the one kept
    kNewest,       // the node keeps it as the leader's newest status
    kSteppedBack,  // kNewest, and this coordinator, which led, steps back: it is behind that one
  };

  // What a standby does in a period.
  enum class Step {
    kFollow,    // the leader is alive: follow on
    kCutOff,    // cut off (see above): follow on, do not take over
    kTakeOver,  // lead from now, under lead().term
    kEnd,       // the leader ended the mission
  };
  struct StandbyDecision {
    Step step = Step::kFollow;
    bool entered_cut_off = false;     // this period made it cut off
    Clock::duration leader_silent_for{};  // kTakeOver: since the leader's last status
  };

  // What this process knows of the environment, for telling a silent leader from a link of its own that is cut.
  struct EnvironmentHeard {
    std::optional<Clock::time_point> measurement;  // when the newest measurement came, if one has
    bool robots_heard = false;                     // some robot's state in it was new in the last rounds
  };

  CoordinatorLeadership(std::uint32_t id, bool standby, double dt_s, Clock::time_point now);

  State state() const;
  bool following() const { return following_; }
  // This coordinator's lead: term 0 for a standby that never led.
  const Lead& lead() const { return lead_; }
  long takeovers() const { return takeovers_; }

  // A coordinator restarted from its state file leads under the term it saved (the robots follow it still).
  void ResumeTerm(std::uint32_t term) { lead_.term = term; }
  // At the top of every iteration of the realtime loop.
  void Iteration(Clock::time_point now);
  // A status of another coordinator, of lead `theirs` and period `tick`.
  Heard HearStatus(const Lead& theirs, std::uint64_t tick, bool finished, Clock::time_point now);
  // A standby's period.
  StandbyDecision StandbyPeriod(const EnvironmentHeard& environment, Clock::time_point now);
  // Whether one last heard at `heard` has been silent for more than kSilentPeriods while this process ran.
  bool Silent(Clock::time_point heard, Clock::time_point now) const;

 private:
  Clock::duration Periods(int k) const;

  double dt_s_;
  Lead lead_;
  bool following_;
  bool cut_off_ = false;
  bool leader_finished_ = false;
  std::optional<Lead> leader_;      // of the newest status kept
  std::uint64_t leader_tick_ = 0;
  Clock::time_point leader_heard_;
  Clock::time_point last_iteration_;
  Clock::time_point awake_since_;   // the end of this process's last stall: silence counts from there
  long takeovers_ = 0;
};

const char* StateName(CoordinatorLeadership::State state);

}  // namespace caging::replication
