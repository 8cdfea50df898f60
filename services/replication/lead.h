// Who leads among the replicas of one role (the coordinators, the environment's replicas): the one of the highest
// term, and of one term the lowest member number (the coordinator id, the replica number). A standby that takes
// over leads under a term one higher than the leader it took over from; a replica that hears one ahead of itself
// follows it. So a leader that was only stalled, not dead, and comes back is behind, whatever its tick, and nobody
// mixes its samples with the new leader's. Plain values: no transport, no clock.
#pragma once

#include <cstdint>
#include <limits>

namespace caging::replication {

struct Lead {
  std::uint32_t term = 0;
  std::uint32_t member = 0;
};
inline bool Ahead(const Lead& a, const Lead& b) { return a.term > b.term || (a.term == b.term && a.member < b.member); }

// Of the samples of one role's replicas, those of the one that leads: none behind the most advanced lead seen. A
// replica that was stopped and comes back still publishing under its old term is not listened to.
class LeadFilter {
 public:
  bool Accept(const Lead& lead) {
    if (Ahead(highest_, lead)) return false;
    highest_ = lead;
    return true;
  }
  // The most advanced lead seen (before any: one behind every lead).
  const Lead& highest() const { return highest_; }

 private:
  Lead highest_{0, std::numeric_limits<std::uint32_t>::max()};  // behind every lead
};

}  // namespace caging::replication
