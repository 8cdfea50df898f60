// What a participant keeps across its own restarts (replication::StateFile stores the values, with a checksum): the
// physical state it simulates or the mission's progress, as declared records. Each record says its fields in one
// place: what a process saves and what a restarted one reads are made from it, never by offsets in the file.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <vector>

#include "caging/mission/mission_types.h"

namespace caging::replication {

// A robot: where it is, its twist (of the last period run) and the wheel torques it applied.
struct SavedRobot {
  Eigen::Vector3d pose = Eigen::Vector3d::Zero();
  Eigen::Vector3d twist = Eigen::Vector3d::Zero();
  Eigen::Vector3d applied = Eigen::Vector3d::Zero();

  static constexpr size_t kValues = 9;
  // Into `values` (resized, so that a period's save does not allocate once it has its size).
  void ToValues(std::vector<double>* values) const;
  static std::optional<SavedRobot> FromValues(const std::vector<double>& values);
};

// The environment: where the caged object is.
struct SavedObject {
  Eigen::Vector2d position = Eigen::Vector2d::Zero();

  static constexpr size_t kValues = 2;
  void ToValues(std::vector<double>* values) const;
  static std::optional<SavedObject> FromValues(const std::vector<double>& values);
};

// The coordinator: the mission as the last period it controlled left it (its step, the phase it ran, the phase its
// agent decided there, the phases' entry times and the parking slots), the leadership term it led under, and when
// it was saved (wall clock, seconds since the epoch).
struct SavedMission {
  MissionOutcome outcome;  // steps, phase, entry_times_s, parking_slots
  PhaseId decided = PhaseId::kFormation;
  std::uint32_t term = 0;
  double saved_unix_s = 0;

  static size_t Values(int robots) { return 3 + (kPhaseCount + 1) + static_cast<size_t>(robots) + 2; }
  void ToValues(std::vector<double>* values) const;
  // Nothing for values of another size, or out of range (a phase that is none, a parking slot not of the team, a
  // step or term that is not a whole number from 0 on).
  static std::optional<SavedMission> FromValues(const std::vector<double>& values, int robots);
};

}  // namespace caging::replication
