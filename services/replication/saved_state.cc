#include "saved_state.h"

#include <cmath>

namespace caging::replication {

namespace {

// Whether v is a whole number in [lowest, highest].
bool Whole(double v, double lowest, double highest) { return v == std::floor(v) && v >= lowest && v <= highest; }

}  // namespace

void SavedRobot::ToValues(std::vector<double>* values) const {
  values->resize(kValues);
  for (int k = 0; k < 3; ++k) {
    (*values)[k] = pose(k);
    (*values)[3 + k] = twist(k);
    (*values)[6 + k] = applied(k);
  }
}

std::optional<SavedRobot> SavedRobot::FromValues(const std::vector<double>& values) {
  if (values.size() != kValues) return std::nullopt;
  SavedRobot r;
  for (int k = 0; k < 3; ++k) {
    r.pose(k) = values[k];
    r.twist(k) = values[3 + k];
    r.applied(k) = values[6 + k];
  }
  return r;
}

void SavedObject::ToValues(std::vector<double>* values) const {
  values->resize(kValues);
  (*values)[0] = position.x();
  (*values)[1] = position.y();
}

std::optional<SavedObject> SavedObject::FromValues(const std::vector<double>& values) {
  if (values.size() != kValues) return std::nullopt;
  return SavedObject{Eigen::Vector2d(values[0], values[1])};
}

void SavedMission::ToValues(std::vector<double>* values) const {
  values->clear();
  values->push_back(static_cast<double>(outcome.steps));
  values->push_back(static_cast<int>(outcome.phase));
  values->push_back(static_cast<int>(decided));
  for (const std::optional<double>& t : outcome.entry_times_s) values->push_back(t ? *t : -1.0);
  for (int slot : outcome.parking_slots) values->push_back(slot);
  values->push_back(term);
  values->push_back(saved_unix_s);
}

std::optional<SavedMission> SavedMission::FromValues(const std::vector<double>& values, int robots) {
  if (robots < 1 || values.size() != Values(robots)) return std::nullopt;
  size_t k = 0;
  SavedMission m;
  const double steps = values[k++], phase = values[k++], decided = values[k++];
  if (!Whole(steps, 0, 1e15) || !Whole(phase, 0, kPhaseCount) || !Whole(decided, 0, kPhaseCount)) return std::nullopt;
  m.outcome.steps = static_cast<long>(steps);
  m.outcome.phase = static_cast<PhaseId>(static_cast<int>(phase));
  m.decided = static_cast<PhaseId>(static_cast<int>(decided));
  for (std::optional<double>& t : m.outcome.entry_times_s) {
    const double v = values[k++];
    if (v >= 0) t = v;  // -1: not entered
  }
  for (int i = 0; i < robots; ++i) {
    const double slot = values[k++];
    if (!Whole(slot, 0, robots - 1)) return std::nullopt;
    m.outcome.parking_slots.push_back(static_cast<int>(slot));
  }
  const double term = values[k++];
  if (!Whole(term, 0, 4294967295.0)) return std::nullopt;
  m.term = static_cast<std::uint32_t>(term);
  m.saved_unix_s = values[k++];
  return m;
}

}  // namespace caging::replication
