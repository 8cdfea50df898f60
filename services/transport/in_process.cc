#include "transport/in_process.h"

namespace caging::transport {

long InProcessTransport::DeliverAll() {
  long delivered = 0;
  while (!queue_.empty()) {
    const Message message = std::move(queue_.front());  // a handler may send: the queue grows under it
    queue_.pop_front();
    std::visit(
        [&](const auto& m) {
          using M = std::decay_t<decltype(m)>;
          for (const Handler<M>& handle : std::get<std::vector<Handler<M>>>(handlers_)) handle(m);
        },
        message);
    ++delivered;
  }
  return delivered;
}

}  // namespace caging::transport
