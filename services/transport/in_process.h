// The in-process transport: what a node sends is queued, and delivered, in the order it was sent, to every handler
// subscribed to its type. One thread runs every node of a mission on it: no timing, no threads, no middleware.
// Its clock counts a microsecond at each reading, so stamps are ordered and a run is the same every time.
#pragma once

#include <cstdint>
#include <deque>
#include <functional>
#include <tuple>
#include <variant>
#include <vector>

#include "transport/transport.h"

namespace caging::transport {

class InProcessTransport final : public Transport {
 public:
  template <class Message>
  using Handler = std::function<void(const Message&)>;

  // Handlers are called in the order they subscribed; a handler may send (what it sends is queued behind).
  template <class Message>
  void Subscribe(Handler<Message> handler) {
    std::get<std::vector<Handler<Message>>>(handlers_).push_back(std::move(handler));
  }

  // Delivers what was sent until nothing is left; how many messages that was.
  long DeliverAll();

  void Send(const msg::RobotState& state) override { queue_.emplace_back(state); }
  void Send(const msg::TeamMeasurement& measurement) override { queue_.emplace_back(measurement); }
  void Send(const msg::TeamCommand& command) override { queue_.emplace_back(command); }
  void Send(const msg::StepStatus& status) override { queue_.emplace_back(status); }
  void Send(const msg::MissionEnd& end) override { queue_.emplace_back(end); }
  std::uint64_t NowNs() override { return now_ns_ += 1000; }

 private:
  using Message = std::variant<msg::RobotState, msg::TeamMeasurement, msg::TeamCommand, msg::StepStatus,
                               msg::MissionEnd>;
  std::deque<Message> queue_;
  std::tuple<std::vector<Handler<msg::RobotState>>, std::vector<Handler<msg::TeamMeasurement>>,
             std::vector<Handler<msg::TeamCommand>>, std::vector<Handler<msg::StepStatus>>,
             std::vector<Handler<msg::MissionEnd>>>
      handlers_;
  std::uint64_t now_ns_ = 0;
};

}  // namespace caging::transport
