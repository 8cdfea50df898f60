// The seam between a node and what carries its messages: a node sends through a Transport, and whoever runs the
// node hands it what arrived. Two implementations: Fast DDS between processes and hosts (dds_transport.h), and a
// queue in one process (in_process.h), on which a whole lockstep mission runs in one thread, as caging-sim does
// in memory, with the same bytes out.
#pragma once

#include <cstdint>

#include "caging/messages.h"

namespace caging::transport {

class Transport {
 public:
  virtual ~Transport() = default;
  virtual void Send(const msg::RobotState& state) = 0;
  virtual void Send(const msg::TeamMeasurement& measurement) = 0;
  virtual void Send(const msg::TeamCommand& command) = 0;
  virtual void Send(const msg::StepStatus& status) = 0;
  virtual void Send(const msg::MissionEnd& end) = 0;
  // Waits, a bounded time, until what was sent on `topic` has reached the readers matched: the last samples of a
  // participant about to go reach its readers only so. In one process everything sent is delivered in order.
  enum class Topic { kRobotState, kMeasurement, kCommand, kStatus, kMissionEnd };
  virtual void AwaitDelivered(Topic) {}
  // The clock a node stamps what it sends with, in nanoseconds: the host's steady clock between processes (the
  // latency legs and the order of a robot's states across replicas come from those stamps).
  virtual std::uint64_t NowNs() = 0;
};

}  // namespace caging::transport
