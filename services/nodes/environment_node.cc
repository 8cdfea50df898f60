#include "nodes/environment_node.h"

#include <algorithm>
#include <cmath>
#include <iostream>

#include "replication/participant.h"
#include "replication/saved_state.h"

namespace caging::nodes {

namespace {

using replication::EnvironmentReplica;

// A robot whose state has not come for this many periods is not waited for: it publishes on every boundary.
constexpr double kSilentRobotPeriods = 2.0;

}  // namespace

EnvironmentNode::EnvironmentNode(const Scene& scene, wire::Mode mode, std::uint32_t replica, bool standby,
                                 const std::string& state_file, transport::Transport& transport,
                                 Clock::time_point now)
    : scene_(scene),
      n_(scene.robots()),
      mode_(mode),
      replica_(replica),
      name_(replication::ParticipantId::Member(replication::Role::kEnvironment, replica).Name()),
      transport_(transport),
      model_(scene.robot),
      obstacles_(scene.obstacles, scene.obstacle_height_m),
      physics_(model_, obstacles_, scene.object, scene.contact),
      state_file_(state_file),
      replication_(replica, standby, scene.dt_s, now),
      team_(n_),
      contact_(Eigen::VectorXd::Zero(3 * n_)),
      have_(n_),
      missing_(n_),
      states_used_(n_),
      heard_(n_),
      reported_(n_) {
  proximity_.Resize(n_, obstacles_.size());
  object_.position = scene.object_start;
}

std::optional<Eigen::Vector2d> EnvironmentNode::ResumeFromStateFile() {
  const auto values = state_file_.Load(replication::SavedObject::kValues);
  const auto saved = values ? replication::SavedObject::FromValues(*values) : std::nullopt;
  if (!saved || !replication_.leading()) return std::nullopt;
  object_.position = saved->position;
  return saved->position;
}

void EnvironmentNode::Receive(const msg::RobotState& s, Clock::time_point arrived) {
  ++figures_.received;
  const int i = static_cast<int>(s.robot_id());
  const bool lockstep = mode_ == wire::Mode::kLockstep;
  if (i < 0 || i >= n_ || !wire::IsFinite(s) || (lockstep && (s.tick() != tick_ || have_[i]))) return;
  if (s.coordinator_term() > 0) followed_.Accept(wire::LeadOf(s));
  wire::FromMessage(s, &team_);
  states_used_[i] = s;
  heard_[i] = arrived;
  if (!have_[i]) --missing_;
  have_[i] = true;
  if (!lockstep || missing_ > 0 || finished_) return;
  // Lockstep: every robot's state of the period is in.
  MeasureAndAdvance(true);
  std::fill(have_.begin(), have_.end(), false);
  missing_ = n_;
}

void EnvironmentNode::Receive(const msg::TeamMeasurement& m, Clock::time_point arrived) {
  if (m.replica() == replica_ || wire::WhatIsWrong(m, n_, obstacles_.size()) != nullptr) return;
  const EnvironmentReplica::Heard heard = replication_.HearReplica(wire::LeadOf(m), arrived);
  if (heard == EnvironmentReplica::Heard::kSteppedBack) {
    std::cerr << name_ << ": replica " << m.replica() << " leads (term " << m.term() << "): following it\n";
  }
  if (heard != EnvironmentReplica::Heard::kIgnored) leader_measurement_ = m;
}

void EnvironmentNode::Receive(const msg::MissionEnd& end) {
  // A coordinator replaced while it was away may end the mission it no longer leads: not when the robots follow
  // one ahead of it. (One the robots have not reported following yet is not behind.)
  const wire::Lead ending = wire::LeadOf(end);
  const wire::Lead& followed = followed_.highest();
  if (wire::Ahead(followed, ending)) {
    std::cerr << name_ << ": ignored the end of the mission from coordinator " << ending.member << " (term "
              << ending.term << "): the robots follow coordinator " << followed.member << " (term " << followed.term
              << ")\n";
    return;
  }
  finished_ = true;
}

int EnvironmentNode::LiveRobotsNotFresh(Clock::time_point period_start, Clock::time_point now) const {
  const auto silent = std::chrono::nanoseconds(static_cast<long long>(kSilentRobotPeriods * scene_.dt_s * 1e9));
  int not_fresh = 0;
  for (int i = 0; i < n_; ++i) not_fresh += heard_[i] < period_start && now - heard_[i] <= silent;
  return not_fresh;
}

bool EnvironmentNode::HeardEveryRobot() const {
  return std::all_of(have_.begin(), have_.end(), [](bool b) { return b; });
}

// Measures period `tick_` (publishing it when this replica leads) and advances the object over it.
void EnvironmentNode::MeasureAndAdvance(bool publish) {
  physics_.ComputeContacts(team_, object_, &contact_, &push_);
  if (publish) {
    obstacles_.QueryAll(team_, &proximity_);
    wire::ToMessage(tick_, states_used_, object_, proximity_, contact_, replica_, replication_.term(),
                    transport_.NowNs(), &measurement_);
    transport_.Send(measurement_);
    ++figures_.sent;
  }
  physics_.AdvanceObject(scene_.dt_s, push_, &object_);
  ++periods_since_adopted_;
  replication::SavedObject{object_.position}.ToValues(&saved_object_);
  state_file_.Save(saved_object_);
  ++tick_;
}

// Brings the object to the start of the period `periods` after that of the leader's measurement `m`: on from where
// it is if it was taken from `m` and is not past that period yet, else from `m`'s.
void EnvironmentNode::AdvanceFromLeader(const msg::TeamMeasurement& m, int periods) {
  if (!Taken(m) || periods_since_adopted_ > periods) {
    object_ = wire::ObjectOf(m);
    adopted_ = m;
    periods_since_adopted_ = 0;
  }
  for (; periods_since_adopted_ < periods; ++periods_since_adopted_) {
    physics_.ComputeContacts(team_, object_, &contact_, &push_);
    physics_.AdvanceObject(scene_.dt_s, push_, &object_);
  }
}

const std::vector<bool>& EnvironmentNode::ReportedSince(Clock::time_point period_start) {
  for (int i = 0; i < n_; ++i) reported_[i] = heard_[i] >= period_start;
  return reported_;
}

std::optional<int> EnvironmentNode::PeriodsBeforeLeaders(Clock::time_point period_start) {
  return wire::PeriodsBefore(*leader_measurement_, states_used_, ReportedSince(period_start), scene_.dt_s);
}

bool EnvironmentNode::HasLeadersMeasurementOf(Clock::time_point period_start) {
  if (!leader_measurement_) return false;
  const std::optional<int> before = PeriodsBeforeLeaders(period_start);
  return before ? *before <= 0 : !Taken(*leader_measurement_);  // with no robot reported, a new one is this period's
}

void EnvironmentNode::StandbyPeriod(bool heard, Clock::time_point period_start, Clock::time_point now) {
  EnvironmentReplica::StandbyInputs in;
  in.have_leader = leader_measurement_.has_value();
  in.leaders_of_period = heard && in.have_leader;
  if (in.have_leader) {
    in.taken = Taken(*leader_measurement_);
    const std::vector<bool>& reported = ReportedSince(period_start);
    in.hears_no_robot = std::none_of(reported.begin(), reported.end(), [](bool r) { return r; });
    if (!in.leaders_of_period) {
      in.periods_before = PeriodsBeforeLeaders(period_start).value_or(in.taken ? periods_since_adopted_ : 1);
    }
  }
  const EnvironmentReplica::Decision d = replication_.StandbyPeriod(in, now);
  if (d.entered_cut_off) {
    std::cerr << name_ << ": neither the leader's object nor any robot's state came in tick " << tick_
              << ": cut off from them, not taking over\n";
  }
  if (d.action == EnvironmentReplica::Action::kTakeOver) {
    std::cerr << name_ << ": taking over at tick " << tick_ << " (term " << replication_.term()
              << "): the leader's object of this period did not come";
    if (d.leader_gone) {
      std::cerr << ", nor any of the leader's for " << std::lround(d.silent_periods) << " periods, and this replica "
                << "was not in step; the object of its newest, of " << in.periods_before << " period(s) before, "
                << "where it stood since\n";
    } else {
      std::cerr << "; the object from its newest, of " << in.periods_before << " period(s) before\n";
    }
  }
  Carry(d);
}

// Does what the replication decided for the period.
void EnvironmentNode::Carry(const EnvironmentReplica::Decision& d) {
  using Action = EnvironmentReplica::Action;
  switch (d.action) {
    case Action::kNothing: return;
    case Action::kMeasure: MeasureAndAdvance(true); return;
    case Action::kFollow:
      AdvanceFromLeader(*leader_measurement_, 0);
      MeasureAndAdvance(false);
      return;
    case Action::kCatchUp:
      AdvanceFromLeader(*leader_measurement_, d.periods);
      MeasureAndAdvance(false);
      return;
    case Action::kStartOver: AdvanceFromLeader(*leader_measurement_, d.periods); return;
    case Action::kTakeOver:
      AdvanceFromLeader(*leader_measurement_, d.periods);
      MeasureAndAdvance(true);
      return;
  }
}

}  // namespace caging::nodes
