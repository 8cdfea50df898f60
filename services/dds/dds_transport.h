// The Fast DDS transport: a node's messages written on their topics, with the QoS profile of each (the control
// topics' by mode; the status; the mission's end, kept for late joiners). A process opens the writers of what its
// node sends; sending anything else is a programming error. What comes in is read by the process's own readers
// and handed to the node on its own thread (bus.h).
#pragma once

#include <memory>
#include <stdexcept>
#include <string>

#include "bus.h"
#include "caging/messagesPubSubTypes.h"
#include "transport/transport.h"
#include "wire/messages.h"

namespace caging::dds {

// The endpoint profile of the control topics for a mode ("control", or "control_realtime" with a DEADLINE).
inline const char* ControlProfile(wire::Mode mode) {
  return mode == wire::Mode::kLockstep ? "control" : "control_realtime";
}

class DdsTransport final : public transport::Transport {
 public:
  // What a node sends: a flag per topic, or'ed.
  enum Sends : unsigned { kRobotStates = 1, kMeasurements = 2, kCommands = 4, kStatuses = 8, kMissionEnds = 16 };
  DdsTransport(Bus& bus, wire::Mode mode, unsigned sends)
      : state_(Open<msg::RobotStatePubSubType>(bus, sends & kRobotStates, wire::kRobotStateTopic, ControlProfile(mode))),
        measurement_(Open<msg::TeamMeasurementPubSubType>(bus, sends & kMeasurements, wire::kEnvironmentTopic,
                                                          ControlProfile(mode))),
        command_(Open<msg::TeamCommandPubSubType>(bus, sends & kCommands, wire::kCommandTopic, ControlProfile(mode))),
        status_(Open<msg::StepStatusPubSubType>(bus, sends & kStatuses, wire::kStatusTopic, "status")),
        mission_end_(Open<msg::MissionEndPubSubType>(bus, sends & kMissionEnds, wire::kMissionEndTopic, "announce")) {}

  void Send(const msg::RobotState& state) override { Opened(state_, "robot states").Write(state); }
  void Send(const msg::TeamMeasurement& measurement) override {
    Opened(measurement_, "measurements").Write(measurement);
  }
  void Send(const msg::TeamCommand& command) override { Opened(command_, "commands").Write(command); }
  void Send(const msg::StepStatus& status) override { Opened(status_, "statuses").Write(status); }
  void Send(const msg::MissionEnd& end) override { Opened(mission_end_, "mission ends").Write(end); }
  std::uint64_t NowNs() override { return wire::NowNs(); }
  // Up to 2 s (Writer::AwaitAcknowledged).
  void AwaitDelivered(Topic topic) override {
    switch (topic) {
      case Topic::kRobotState: return state_writer().AwaitAcknowledged();
      case Topic::kMeasurement: return measurement_writer().AwaitAcknowledged();
      case Topic::kCommand: return command_writer().AwaitAcknowledged();
      case Topic::kStatus: return status_writer().AwaitAcknowledged();
      case Topic::kMissionEnd: return mission_end_writer().AwaitAcknowledged();
    }
  }

  // The writers, for what only Fast DDS has: who matched them, and waiting for their readers' acknowledgements.
  Writer<msg::RobotStatePubSubType>& state_writer() { return Opened(state_, "robot states"); }
  Writer<msg::TeamMeasurementPubSubType>& measurement_writer() { return Opened(measurement_, "measurements"); }
  Writer<msg::TeamCommandPubSubType>& command_writer() { return Opened(command_, "commands"); }
  Writer<msg::StepStatusPubSubType>& status_writer() { return Opened(status_, "statuses"); }
  Writer<msg::MissionEndPubSubType>& mission_end_writer() { return Opened(mission_end_, "mission ends"); }

 private:
  template <class PubSubType>
  static std::unique_ptr<Writer<PubSubType>> Open(Bus& bus, bool wanted, const char* topic, const char* profile) {
    return wanted ? std::make_unique<Writer<PubSubType>>(bus, topic, profile) : nullptr;
  }
  template <class W>
  static W& Opened(const std::unique_ptr<W>& writer, const char* what) {
    if (!writer) throw std::logic_error(std::string("this process opened no writer of ") + what);
    return *writer;
  }

  std::unique_ptr<Writer<msg::RobotStatePubSubType>> state_;
  std::unique_ptr<Writer<msg::TeamMeasurementPubSubType>> measurement_;
  std::unique_ptr<Writer<msg::TeamCommandPubSubType>> command_;
  std::unique_ptr<Writer<msg::StepStatusPubSubType>> status_;
  std::unique_ptr<Writer<msg::MissionEndPubSubType>> mission_end_;
};

}  // namespace caging::dds
