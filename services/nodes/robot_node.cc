#include "nodes/robot_node.h"

#include <cmath>
#include <iostream>

#include "replication/participant.h"
#include "replication/saved_state.h"

namespace caging::nodes {

RobotNode::RobotNode(const Scene& scene, int id, std::set<std::uint32_t> coordinators, wire::Mode mode,
                     const std::string& state_file, transport::Transport& transport)
    : scene_(scene),
      id_(id),
      mode_(mode),
      name_(replication::ParticipantId::Robot(id).Name()),
      coordinators_(std::move(coordinators)),
      transport_(transport),
      model_(scene.robot),
      obstacles_(scene.obstacles, scene.obstacle_height_m),
      physics_(model_, obstacles_, scene.object, scene.contact),
      state_file_(state_file),
      team_(scene.robots()) {
  // A latency a period, kept for the figures: reserved for the longest mission, so that a period allocates nothing.
  const auto periods = static_cast<size_t>(std::ceil(scene.max_sim_time_s / scene.dt_s)) + 1;
  for (std::vector<double>* v :
       {&figures_.latency_us, &figures_.to_measurement_us, &figures_.to_command_us, &figures_.to_applied_us}) {
    v->reserve(periods);
  }
  team_.q.segment<3>(3 * id) = scene.robot_start[id];
  // A restart: the robot is where the hardware is. Its drives stopped with the process that commanded them, so it
  // stands still there (the twist saved is that of the last period run). The object is wherever the mission took
  // it: unknown until a command reports it, not at its start.
  const auto values = state_file_.Load(replication::SavedRobot::kValues);
  if (const auto saved = values ? replication::SavedRobot::FromValues(*values) : std::nullopt) {
    team_.q.segment<3>(3 * id) = saved->pose;
    resumed_pose_ = saved->pose;
  } else {
    last_object_ = ObjectState{scene.object_start, Eigen::Vector2d::Zero()};
  }
}

void RobotNode::PublishState(std::uint64_t tick) {
  msg::RobotState out = wire::ToMessage(id_, tick, team_, applied_, transport_.NowNs());
  out.holding(holding_);
  if (following_) {
    out.coordinator_id(following_->member);
    out.coordinator_term(following_->term);
  }
  state_stamp_ns_ = out.stamp_ns();
  published_tick_ = tick;
  fresh_.reset();
  transport_.Send(out);
  ++figures_.sent;
}

void RobotNode::Receive(const msg::TeamCommand& c) {
  ++figures_.received;
  const bool lockstep = mode_ == wire::Mode::kLockstep;
  const bool right_tick = lockstep ? c.tick() == published_tick_ && !fresh_
                                   : !last_command_tick_ || c.tick() > *last_command_tick_;
  const bool known = coordinators_.count(c.coordinator_id()) > 0;
  // The coordinator of the highest term leads (wire::Lead): one of a higher term than the one followed took over,
  // and one of a lower term was replaced (it may not know yet: it was stalled, or cut off).
  const wire::Lead lead = wire::LeadOf(c);
  const bool takeover = following_ && wire::Ahead(lead, *following_);
  const bool replaced = following_ && wire::Ahead(*following_, lead);
  const char* wrong = wire::WhatIsWrong(c, scene_.robots());
  // The end of the mission, for whatever tick, from a known coordinator not replaced (the one followed, or one that
  // took over in the last periods).
  if (c.finished() && !wrong && known && !replaced) {
    finished_ = true;
    return;
  }
  // A takeover's clock may be behind the replaced one's last command: its ticks count from there.
  const char* reason = wrong                      ? wrong
                       : !known                   ? "from an unexpected coordinator"
                       : replaced                 ? "from a coordinator of an earlier term"
                       : !right_tick && !takeover ? "for another tick"
                                                  : nullptr;
  if (reason) {
    ++figures_.rejected;
    std::cerr << name_ << ": rejected a command for tick " << c.tick() << " from coordinator " << c.coordinator_id()
              << ": " << reason << "\n";
    return;
  }
  if (takeover) {
    ++figures_.coordinator_switches;
    std::cerr << name_ << ": following coordinator " << lead.member << " (term " << lead.term << ") from tick "
              << c.tick() << ", after coordinator " << following_->member << " (term " << following_->term << ")\n";
  }
  following_ = lead;
  fresh_ = Command{c.stamp_ns(),
                   c.state_stamps_ns()[id_],
                   c.measurement_stamp_ns(),
                   c.safe_stop(),
                   {c.wheel_torques()[3 * id_], c.wheel_torques()[3 * id_ + 1], c.wheel_torques()[3 * id_ + 2]},
                   wire::ContactForceOn(c, id_)};
  last_object_ = wire::ObjectOf(c);
  last_command_tick_ = c.tick();
  if (!lockstep) return;
  // Lockstep: the period runs when its command is in.
  RecordLatency(*fresh_);
  commanded_ = true;
  contact_ = fresh_->contact_force;
  Apply(fresh_->wheel_torques);
  command_age_ = 0;
  PublishState(published_tick_ + 1);
}

void RobotNode::RunPeriod() {
  if (fresh_) {
    command_ = fresh_;
    command_age_ = 0;
    commanded_ = true;
    RecordLatency(*fresh_);
  } else {
    ++command_age_;
  }
  if (answered()) {
    contact_ = fresh_->contact_force;
  } else {
    // No contact measured from this state: the environment or the coordinator is silent or late. The robot works
    // out its contact with the object as last reported (it stays there while the environment, where its physics
    // runs, is down) itself. Neither an old force held (it would push the robot away for ever) nor none (braking
    // would carry the robot into the object). No object heard yet (a robot restarted mid-mission): no contact,
    // rather than one against the object's start, which a robot on the cage overlaps by metres.
    contact_ = last_object_ ? physics_.ContactOnRobot(team_.position(id_), team_.velocity(id_), *last_object_)
                            : Eigen::Vector2d::Zero();
    ++figures_.own_contact_periods;
  }
  holding_ = !(command_ && command_age_ <= kStalePeriods && !command_->safe_stop);
  if (!holding_) {
    Apply(command_->wheel_torques);
    return;
  }
  // No valid command: brake to rest, never an old command reused.
  ++(command_ && command_->safe_stop && command_age_ <= kStalePeriods ? figures_.safe_stop_periods
                                                                      : figures_.stale_periods);
  const Eigen::Vector3d twist = Rotation(team_.heading(id_)).transpose() * team_.qdot.segment<3>(3 * id_);
  const Eigen::Vector3d brake = model_.SafeStopWheelTorques(twist, kSafeStopTimeConstantS);
  Apply({brake.x(), brake.y(), brake.z()});
}

// The latency of a command about to be applied, from the stamp of the state it answers, and its legs.
void RobotNode::RecordLatency(const Command& command) {
  const double now_ns = static_cast<double>(transport_.NowNs());
  const double state_ns = static_cast<double>(command.state_stamp_ns);
  const double measurement_ns = static_cast<double>(command.measurement_stamp_ns);
  const double command_ns = static_cast<double>(command.stamp_ns);
  figures_.latency_us.push_back((now_ns - state_ns) * 1e-3);
  figures_.to_measurement_us.push_back((measurement_ns - state_ns) * 1e-3);
  figures_.to_command_us.push_back((command_ns - measurement_ns) * 1e-3);
  figures_.to_applied_us.push_back((now_ns - command_ns) * 1e-3);
}

void RobotNode::Apply(const std::array<double, 3>& wheel_torques) {
  const Eigen::Vector3d torques(wheel_torques[0], wheel_torques[1], wheel_torques[2]);
  AdvanceRobot(model_, scene_.dt_s, scene_.contact.substeps, torques, contact_, team_.q.segment<3>(3 * id_),
               team_.qdot.segment<3>(3 * id_));
  applied_ = model_.ClipWheelTorques(torques);
  ++figures_.ticks;
  replication::SavedRobot{team_.q.segment<3>(3 * id_), team_.qdot.segment<3>(3 * id_), applied_}.ToValues(&saved_);
  state_file_.Save(saved_);
}

}  // namespace caging::nodes
