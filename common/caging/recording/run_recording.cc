#include "caging/recording/run_recording.h"

#include <google/protobuf/descriptor.pb.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <stdexcept>

namespace caging {
namespace {

namespace rec = recording;

std::uint64_t TimeNs(double time_s) { return static_cast<std::uint64_t>(std::llround(time_s * 1e9)); }

rec::Phase ToProto(PhaseId phase) { return static_cast<rec::Phase>(static_cast<int>(phase)); }

void SetVec2(const Eigen::Vector2d& v, config::Vec2* out) {
  out->set_x(v.x());
  out->set_y(v.y());
}

void Copy(const Eigen::VectorXd& v, google::protobuf::RepeatedField<double>* out) {
  out->Clear();
  out->Reserve(static_cast<int>(v.size()));
  for (Eigen::Index i = 0; i < v.size(); ++i) out->Add(v[i]);
}

std::string ReadText(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path + ": cannot read the config file for the recording");
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

void AddWithImports(const google::protobuf::FileDescriptor* file, std::set<std::string>* seen,
                    google::protobuf::FileDescriptorSet* set) {
  if (!seen->insert(file->name()).second) return;
  for (int i = 0; i < file->dependency_count(); ++i) AddWithImports(file->dependency(i), seen, set);
  file->CopyTo(set->add_file());
}

}  // namespace

std::string FileDescriptorSetOf(const google::protobuf::Descriptor* descriptor) {
  google::protobuf::FileDescriptorSet set;
  std::set<std::string> seen;
  AddWithImports(descriptor->file(), &seen, &set);
  return set.SerializeAsString();
}

template <typename Message>
std::uint16_t RunRecording::Channel(const std::string& topic) {
  const google::protobuf::Descriptor* d = Message::descriptor();
  const std::uint16_t schema = writer_->AddSchema(d->full_name(), "protobuf", FileDescriptorSetOf(d));
  return writer_->AddChannel(schema, topic, "protobuf");
}

recording::FaultEvent ToFaultEvent(const FaultReport& fault, std::uint32_t id) {
  using Kind = recording::FaultEvent;
  recording::FaultEvent event;
  event.set_id(id);
  switch (fault.kind) {
    case ParticipantFault::kKill: event.set_kind(Kind::KIND_KILL); break;
    case ParticipantFault::kFreeze: event.set_kind(Kind::KIND_FREEZE); break;
    case ParticipantFault::kDelay: event.set_kind(Kind::KIND_DELAY); break;
    case ParticipantFault::kDrop: event.set_kind(Kind::KIND_MEASUREMENT_DROP); break;
    case ParticipantFault::kStale: event.set_kind(Kind::KIND_MEASUREMENT_FREEZE); break;
    case ParticipantFault::kSpin: event.set_kind(Kind::KIND_RUNAWAY); break;
    case ParticipantFault::kCrash: event.set_kind(Kind::KIND_CRASH); break;
    case ParticipantFault::kSpurious: event.set_kind(Kind::KIND_SPURIOUS_READING); break;
  }
  event.set_participant(fault.participant);
  event.set_detail(fault.detail);
  event.set_injected_time_s(fault.injected_s);
  if (fault.detected_s) event.set_detected_time_s(*fault.detected_s);
  if (fault.recovered_s) event.set_recovered_time_s(*fault.recovered_s);
  return event;
}

RunRecording::RunRecording(const std::string& directory, const Scene& scene, const RunInfo& info)
    : robots_(scene.robots()) {
  const std::string text = ReadText(info.config_path);
  McapWriter::Options options;
  options.library = info.writer;
  // A chunk per simulated second at most: what a killed run can lose. 1 MiB bounds it for large teams.
  options.chunk_duration_ns = 1000000000ULL;
  writer_ = std::make_unique<McapWriter>((std::filesystem::path(directory) / kFileName).string(), options);

  config_ = Channel<rec::RunConfig>("/config");
  obstacles_ = Channel<rec::Obstacles>("/obstacles");
  robot_states_ = Channel<rec::RobotStates>("/robots/state");
  phase_ = Channel<rec::PhaseStatus>("/phase");
  object_ = Channel<rec::ObjectState>("/object");
  transitions_ = Channel<rec::PhaseTransition>("/phase/transitions");
  faults_ = Channel<rec::FaultEvent>("/faults");
  summary_ = Channel<rec::RunSummary>("/summary");

  rec::RunConfig config;
  config.set_scene_name(scene.name);
  config.set_config_path(info.config_path);
  config.set_config_text(text);
  config.set_config_digest(scene.digest);
  config.set_agent(AgentName(info.agent));
  config.set_seed(info.seed);
  config.set_robots(scene.robots());
  config.set_dt_s(scene.dt_s);
  config.set_max_sim_time_s(scene.max_sim_time_s);
  config.set_writer(info.writer);
  Put(config_, 0, config);

  rec::Obstacles obstacles;
  for (const ObstacleSpec& spec : scene.obstacles) {
    config::Obstacle* o = obstacles.add_obstacles();
    o->set_name(spec.name);
    if (spec.kind == ObstacleSpec::Kind::kCylinder) {
      SetVec2(spec.cylinder.center, o->mutable_cylinder()->mutable_center());
      o->mutable_cylinder()->set_radius_m(spec.cylinder.radius_m);
    } else {
      config::Box* b = o->mutable_box();
      SetVec2(spec.box.center, b->mutable_center());
      b->set_half_length_x_m(spec.box.half_x_m);
      b->set_half_length_y_m(spec.box.half_y_m);
      b->set_yaw_rad(spec.box.yaw_rad);
    }
  }
  obstacles.set_height_m(scene.obstacle_height_m);
  SetVec2(scene.object_goal, obstacles.mutable_object_goal());
  obstacles.set_object_radius_m(scene.object.radius_m);
  obstacles.set_goal_tolerance_m(scene.goal_tolerance_m);
  Put(obstacles_, 0, obstacles);
  // What the run was is on disk before its first period, whatever happens next.
  writer_->Flush();

  for (int i = 0; i < robots_; ++i) {
    rec::RobotState* r = robot_states_msg_.add_robots();
    r->set_robot(i);
    for (int w = 0; w < 3; ++w) r->add_wheel_torques_nm(0);
  }
}

RunRecording::~RunRecording() = default;

void RunRecording::Put(std::uint16_t channel, double time_s, const google::protobuf::Message& message) {
  buffer_.clear();
  message.SerializeToString(&buffer_);
  const std::uint64_t t = TimeNs(time_s);
  writer_->Write(channel, t, t, buffer_);
}

void RunRecording::AddStep(const StepRecord& record) {
  robot_states_msg_.set_step(record.step);
  robot_states_msg_.set_time_s(record.time_s);
  for (int i = 0; i < robots_; ++i) {
    rec::RobotState* r = robot_states_msg_.mutable_robots(i);
    config::Pose2* pose = r->mutable_pose();
    pose->set_x(record.pose[3 * i]);
    pose->set_y(record.pose[3 * i + 1]);
    pose->set_theta_rad(record.pose[3 * i + 2]);
    rec::BodyTwist* twist = r->mutable_body_twist();
    twist->set_u_m_s(record.body_twist[3 * i]);
    twist->set_v_m_s(record.body_twist[3 * i + 1]);
    twist->set_omega_rad_s(record.body_twist[3 * i + 2]);
    rec::BodyWrench* wrench = r->mutable_wrench_requested();
    wrench->set_fx_n(record.wrench_requested[3 * i]);
    wrench->set_fy_n(record.wrench_requested[3 * i + 1]);
    wrench->set_mz_nm(record.wrench_requested[3 * i + 2]);
    for (int w = 0; w < 3; ++w) r->set_wheel_torques_nm(w, record.wheel_torques[3 * i + w]);
  }
  Put(robot_states_, record.time_s, robot_states_msg_);

  phase_msg_.set_step(record.step);
  phase_msg_.set_time_s(record.time_s);
  phase_msg_.set_phase(ToProto(record.phase));
  phase_msg_.set_alpha(record.alpha);
  phase_msg_.set_phase_error_norm(record.phase_error_norm);
  rec::TaskErrors* errors = phase_msg_.mutable_task_errors();
  const TaskErrorLog& e = record.errors;
  const Eigen::VectorXd none;
  Copy(e.has_obstacle ? e.obstacle_margin : none, errors->mutable_obstacle_margin_m());
  Copy(e.has_collision ? e.collision_margin : none, errors->mutable_collision_margin_m());
  Copy(e.has_permissible ? e.permissible_margin : none, errors->mutable_permissible_margin_m());
  Copy(e.has_circle ? e.circle : none, errors->mutable_circle_error());
  Copy(e.has_regulation ? e.regulation : none, errors->mutable_regulation_error());
  Copy(e.has_cooperative ? Eigen::VectorXd(e.cooperative) : none, errors->mutable_cooperative_error_m());
  Put(phase_, record.time_s, phase_msg_);

  object_msg_.set_step(record.step);
  object_msg_.set_time_s(record.time_s);
  SetVec2(record.object.position, object_msg_.mutable_position());
  SetVec2(record.object.velocity, object_msg_.mutable_velocity());
  Put(object_, record.time_s, object_msg_);
}

void RunRecording::AddPhaseTransition(double time_s, PhaseId from, PhaseId to) {
  rec::PhaseTransition transition;
  transition.set_time_s(time_s);
  transition.set_from(ToProto(from));
  transition.set_to(ToProto(to));
  Put(transitions_, time_s, transition);
}

void RunRecording::AddFault(const rec::FaultEvent& fault) {
  // Stamped with the latest instant it knows of: the message says what was known then.
  double t = 0;
  if (fault.has_injected_time_s()) t = std::max(t, fault.injected_time_s());
  if (fault.has_detected_time_s()) t = std::max(t, fault.detected_time_s());
  if (fault.has_recovered_time_s()) t = std::max(t, fault.recovered_time_s());
  Put(faults_, t, fault);
  // A fault is rare and what one wants to see after a crash: on disk at once.
  writer_->Flush();
}

void RunRecording::Finish(const MissionSummary& summary) {
  rec::RunSummary s;
  s.set_success(summary.success);
  for (const std::string& f : summary.failures) s.add_failures(f);
  s.set_sim_time_s(summary.sim_time_s);
  s.set_steps(summary.steps);
  s.set_recorded_steps(summary.recorded_steps);
  if (std::isfinite(summary.final_object_error_m)) s.set_final_object_error_m(summary.final_object_error_m);
  if (std::isfinite(summary.final_parking_error_m)) s.set_final_parking_error_m(summary.final_parking_error_m);
  s.set_caged_fraction_in_manipulation(summary.caged_fraction_in_manipulation);
  for (const auto& t : summary.phase_entry_times_s) s.add_phase_entry_times_s(t ? *t : -1.0);
  Put(summary_, summary.sim_time_s, s);
  writer_->Close();
}

recording::FaultEvent NumericalFaultEvent(const NumericalFault& fault, double time_s, const std::string& program,
                                          std::uint32_t id) {
  recording::FaultEvent event;
  event.set_id(id);
  event.set_kind(recording::FaultEvent::KIND_NUMERICAL);
  event.set_participant(program);
  event.set_detail(fault.what());
  event.set_injected_time_s(time_s);
  event.set_detected_time_s(time_s);
  return event;
}

}  // namespace caging
