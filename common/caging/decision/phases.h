// The four action phases of paper Table 2 (eqs. 37-40), each a stack of tasks with one strict level per task,
// highest priority first, closed by the damping level.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "caging/scene/scene.h"
#include "caging/control/tasks.h"

namespace caging {

enum class PhaseId { kFormation = 0, kGrip = 1, kManipulation = 2, kWaiting = 3, kDone = 4 };
constexpr int kPhaseCount = 4;
const char* PhaseName(PhaseId phase);

struct PhaseStack {
  PhaseId id;
  TaskStack levels;
};

// Builds the four stacks from the scene. The waiting phase's regulation targets are set when it is entered
// (AssignParking); until then they are the scene's parking poses in order.
std::vector<PhaseStack> BuildPhases(const Scene& scene);
// Their task stacks, in the same order (for sizing a controller for all of them).
std::vector<const TaskStack*> TaskStacksOf(const std::vector<PhaseStack>& phases);

// Which parking slot each robot takes: the rotation of the slots' angular order about the goal that matches the
// robots' angular order about the object with the least total squared distance. Robots keep their order around
// the object while caging it, so no two paths cross the object or each other. Returns slot index per robot.
std::vector<int> AssignParking(const std::vector<Eigen::Vector2d>& robots, const Eigen::Vector2d& object,
                               const std::vector<Eigen::Vector3d>& slots, const Eigen::Vector2d& goal);

IndividualRegulationTask* WaitingRegulation(PhaseStack& waiting);

}  // namespace caging
