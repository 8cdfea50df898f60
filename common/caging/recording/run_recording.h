// A run's recording, DIR/run.mcap: the run's config, every control period's states and phase, the phase
// transitions, the faults and the verdict, as protobuf messages (idl/caging/recording.proto) on these topics:
//
//   /config              caging.recording.RunConfig        once, at the start
//   /obstacles           caging.recording.Obstacles        once, at the start
//   /robots/state        caging.recording.RobotStates      every period
//   /phase               caging.recording.PhaseStatus      every period
//   /object              caging.recording.ObjectState      every period
//   /phase/transitions   caging.recording.PhaseTransition  when the phase changes
//   /faults              caging.recording.FaultEvent       when a fault is injected, detected or recovered
//   /summary             caging.recording.RunSummary       once, when the run ends
//
// log_time (and publish_time) of a message is its simulated time in nanoseconds. The file is written in place and
// flushed at least once per simulated second (McapWriter): a killed run leaves everything up to the last flush.
#pragma once

#include <memory>
#include <string>

#include "caging/recording/mcap_writer.h"
#include "caging/mission/mission_types.h"
#include "caging/recording.pb.h"
#include "caging/scene/scene.h"

namespace caging {

struct RunInfo {
  std::string config_path;  // read again for /config: the recording carries the file as it was
  AgentKind agent = AgentKind::kDtmc;
  std::uint64_t seed = 0;
  std::string writer;       // the program, e.g. "caging-sim"
};

// Serialized google.protobuf.FileDescriptorSet of the message's file and every file it imports, imports first:
// what an MCAP protobuf schema carries.
std::string FileDescriptorSetOf(const google::protobuf::Descriptor* descriptor);

// A fault of a distributed run as the recording keeps it (every ParticipantFault has a kind of its own).
recording::FaultEvent ToFaultEvent(const FaultReport& fault, std::uint32_t id);

class RunRecording {
 public:
  static constexpr const char* kFileName = "run.mcap";

  // Creates DIR/run.mcap and writes /config and /obstacles. Throws McapError (the file) or std::runtime_error
  // (the config file cannot be read).
  RunRecording(const std::string& directory, const Scene& scene, const RunInfo& info);
  ~RunRecording();
  RunRecording(const RunRecording&) = delete;
  RunRecording& operator=(const RunRecording&) = delete;

  void AddStep(const StepRecord& record);
  void AddPhaseTransition(double time_s, PhaseId from, PhaseId to);
  void AddFault(const recording::FaultEvent& fault);
  // Writes /summary and completes the file (summary section, footer).
  void Finish(const MissionSummary& summary);

  const McapWriter& writer() const { return *writer_; }

 private:
  template <typename Message>
  std::uint16_t Channel(const std::string& topic);
  void Put(std::uint16_t channel, double time_s, const google::protobuf::Message& message);

  int robots_;
  std::unique_ptr<McapWriter> writer_;
  std::uint16_t config_, obstacles_, robot_states_, phase_, object_, transitions_, faults_, summary_;
  // Reused every period, so that a step costs no message construction.
  recording::RobotStates robot_states_msg_;
  recording::PhaseStatus phase_msg_;
  recording::ObjectState object_msg_;
  std::string buffer_;
};

// A numerical fault as the recording keeps it, found the moment it arose, by `program` (the one that stopped).
recording::FaultEvent NumericalFaultEvent(const NumericalFault& fault, double time_s, const std::string& program,
                                          std::uint32_t id);

}  // namespace caging
