#include "caging/decision/phases.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

namespace caging {

const char* PhaseName(PhaseId phase) {
  switch (phase) {
    case PhaseId::kFormation: return "formation";
    case PhaseId::kGrip: return "grip";
    case PhaseId::kManipulation: return "manipulation";
    case PhaseId::kWaiting: return "waiting";
    case PhaseId::kDone: return "done";
  }
  return "unknown";
}

namespace {

PhaseStack MakeFormationLike(PhaseId id, const FormationPhaseParams& p, const Scene& scene) {
  PhaseStack stack{id, {}};
  stack.levels.push_back(std::make_unique<ObstacleAvoidanceTask>(p.obstacle.params, p.obstacle.gains, p.object));
  stack.levels.push_back(std::make_unique<CollisionAvoidanceTask>(p.collision.params, p.collision.gains));
  stack.levels.push_back(std::make_unique<CircleFormationTask>(scene.formation_radius_m, p.circle));
  return stack;
}

}  // namespace

std::vector<PhaseStack> BuildPhases(const Scene& scene) {
  std::vector<PhaseStack> phases;
  phases.push_back(MakeFormationLike(PhaseId::kFormation, scene.formation, scene));
  phases.push_back(MakeFormationLike(PhaseId::kGrip, scene.grip, scene));

  const ManipulationPhaseParams& m = scene.manipulation;
  PhaseStack manipulation{PhaseId::kManipulation, {}};
  // No object row here: the robots must touch the object to push it.
  manipulation.levels.push_back(
      std::make_unique<ObstacleAvoidanceTask>(m.obstacle.params, m.obstacle.gains, std::nullopt));
  manipulation.levels.push_back(std::make_unique<CollisionAvoidanceTask>(m.collision.params, m.collision.gains));
  manipulation.levels.push_back(
      std::make_unique<PermissibleRegionTask>(m.permissible_radius_m, m.permissible.params, m.permissible.gains));
  manipulation.levels.push_back(std::make_unique<CooperativeRegulationTask>(scene.object_goal, m.cooperative));
  phases.push_back(std::move(manipulation));

  const WaitingPhaseParams& w = scene.waiting;
  PhaseStack waiting{PhaseId::kWaiting, {}};
  waiting.levels.push_back(std::make_unique<ObstacleAvoidanceTask>(w.obstacle.params, w.obstacle.gains, w.object));
  waiting.levels.push_back(std::make_unique<CollisionAvoidanceTask>(w.collision.params, w.collision.gains));
  auto regulation = std::make_unique<IndividualRegulationTask>(w.regulation);
  Eigen::VectorXd targets(3 * scene.robots());
  for (int i = 0; i < scene.robots(); ++i) targets.segment<3>(3 * i) = scene.parking[i];
  regulation->set_targets(targets);
  waiting.levels.push_back(std::move(regulation));
  phases.push_back(std::move(waiting));

  for (PhaseStack& phase : phases) {
    phase.levels.push_back(std::make_unique<DampingTask>(scene.null_space_damping_per_s));
  }
  return phases;
}

std::vector<const TaskStack*> TaskStacksOf(const std::vector<PhaseStack>& phases) {
  std::vector<const TaskStack*> stacks;
  for (const PhaseStack& phase : phases) stacks.push_back(&phase.levels);
  return stacks;
}

IndividualRegulationTask* WaitingRegulation(PhaseStack& waiting) {
  for (auto& task : waiting.levels) {
    if (auto* regulation = dynamic_cast<IndividualRegulationTask*>(task.get())) return regulation;
  }
  return nullptr;
}

std::vector<int> AssignParking(const std::vector<Eigen::Vector2d>& robots, const Eigen::Vector2d& object,
                               const std::vector<Eigen::Vector3d>& slots, const Eigen::Vector2d& goal) {
  const int n = static_cast<int>(robots.size());
  auto angular_order = [n](auto angle_of) {
    std::vector<int> order(n);
    std::iota(order.begin(), order.end(), 0);
    std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return angle_of(a) < angle_of(b); });
    return order;
  };
  const std::vector<int> robot_order = angular_order([&](int i) {
    const Eigen::Vector2d d = robots[i] - object;
    return std::atan2(d.y(), d.x());
  });
  const std::vector<int> slot_order = angular_order([&](int k) {
    const Eigen::Vector2d d = slots[k].head<2>() - goal;
    return std::atan2(d.y(), d.x());
  });
  int best_shift = 0;
  double best_cost = std::numeric_limits<double>::infinity();
  for (int shift = 0; shift < n; ++shift) {
    double cost = 0;
    for (int m = 0; m < n; ++m) {
      cost += (robots[robot_order[m]] - slots[slot_order[(m + shift) % n]].head<2>()).squaredNorm();
    }
    if (cost < best_cost) {
      best_cost = cost;
      best_shift = shift;
    }
  }
  std::vector<int> slot_of(n);
  for (int m = 0; m < n; ++m) slot_of[robot_order[m]] = slot_order[(m + best_shift) % n];
  return slot_of;
}

}  // namespace caging
