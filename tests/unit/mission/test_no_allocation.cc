// The control step (every task, both passes of the hierarchy, the wheel torques), the plant step and a whole
// mission's period must not allocate: they are what runs at 100 Hz (allocation_counter.h counts).
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "../allocation_counter.h"
#include "caging/io/config.h"
#include "caging/control/controller.h"
#include "caging/mission/measurement_faults.h"
#include "caging/mission/mission.h"
#include "caging/decision/phases.h"
#include "caging/plant/physics.h"
#include "test_files.h"

namespace caging {
namespace {

using testing::AllocationCounter;
using testing::ConfigPath;

TEST(AllocationCounterTest, SeesAnAllocation) {
  // The counter itself must work, or the tests below prove nothing.
  long seen = 0;
  {
    AllocationCounter counter;
    auto* volatile p = new std::vector<double>(100);
    seen = counter.count();
    delete p;
  }
  EXPECT_GE(seen, 2);
}

class NoAllocationTest : public ::testing::TestWithParam<std::string> {};

TEST_P(NoAllocationTest, ControlAndPlantStepsDoNotAllocate) {
  const Scene scene = LoadScene(ConfigPath(GetParam()));
  const RobotinoModel model(scene.robot);
  const ObstacleField obstacles(scene.obstacles, scene.obstacle_height_m);
  std::vector<PhaseStack> phases = BuildPhases(scene);
  ProximityTable proximity;
  proximity.Resize(scene.robots(), obstacles.size());
  TaskContext context;
  context.proximity = &proximity;
  context.object_position = scene.object_start;
  context.object_radius_m = scene.object.radius_m;
  TaskStackController controller(model, scene.robots(), scene.hierarchy, TaskStacksOf(phases), context);
  PhysicsWorld physics(model, obstacles, scene.object, scene.contact);

  TeamState team(scene.robots());
  for (int i = 0; i < scene.robots(); ++i) team.q.segment<3>(3 * i) = scene.robot_start[i];
  ObjectState object;
  object.position = scene.object_start;
  const int dof = 3 * scene.robots();
  Eigen::VectorXd contact = Eigen::VectorXd::Zero(dof);
  ControlOutput out;
  out.wrench_body.setZero(dof);
  out.wheel_torques.setZero(dof);

  // Every phase, for long enough that inequality rows come and go (robots meet obstacles and each other).
  int most_inequality_rows = 0;
  for (const PhaseStack& phase : phases) {
    long seen = 0;
    for (int step = 0; step < 400; ++step) {
      context.object_position = object.position;
      AllocationCounter counter;
      obstacles.QueryAll(team, &proximity);
      controller.Compute(phase.levels, team, context, contact, scene.compensate_contact_forces, &out);
      physics.Step(scene.dt_s, out.wheel_torques, &team, &object, &contact);
      seen += counter.count();
      for (int l = 0; l < controller.levels(); ++l) {
        if (phase.levels[l]->kind() == Task::Kind::kInequality) {
          most_inequality_rows = std::max(most_inequality_rows, controller.rows(l).count);
        }
      }
    }
    EXPECT_EQ(seen, 0) << "phase " << PhaseName(phase.id) << " allocated " << seen << " times in 400 steps";
    ASSERT_TRUE(team.q.allFinite());
  }
  // The steps measured must have exercised the inequality levels, or this test would prove less than it says.
  EXPECT_GT(most_inequality_rows, 0);
}

// A whole mission, period by period (the coordinator's control with its record and decision, the plant, the
// recorder's observation): no period allocates but those that enter a phase (the waiting phase's parking
// assignment) and the first (the record's vectors take their sizes).
TEST_P(NoAllocationTest, AMissionsPeriodsDoNotAllocate) {
  const Scene scene = LoadScene(ConfigPath(GetParam()));
  Mission mission(scene, AgentKind::kFsm, 1);
  long periods = 0, allocating = 0, entering = 0;
  std::string where;
  while (!mission.finished() && periods < 20000) {
    const PhaseId before = mission.phase();
    long seen = 0;
    {
      AllocationCounter counter;
      mission.Step();
      seen = counter.count();
    }
    const bool entered = mission.phase() != before;
    entering += entered;
    if (seen > 0 && periods > 0 && !entered) {
      if (allocating == 0) where = "period " + std::to_string(periods) + " in " + PhaseName(before);
      ++allocating;
    }
    ++periods;
  }
  EXPECT_EQ(allocating, 0) << allocating << " of " << periods << " periods allocated, the first at " << where;
  EXPECT_GE(entering, 3) << "the mission did not go through its phases";
}

TEST(NoAllocation, MeasurementChannelObserveDoesNotAllocate) {
  // Every model, inside and outside its window, on a 6-robot team.
  std::vector<MeasurementFault> faults = {
      ParseMeasurementFault("drop:robots@0.1+0.4=0.5"), ParseMeasurementFault("stale:robot-2@0.2+0.2"),
      ParseMeasurementFault("spurious:robots@0+0.6=0.5,sigma_xy=0.1,sigma_theta=0.1")};
  MeasurementChannel channel(6, faults, 3);
  TeamState truth(6);
  long seen = 0;
  double checksum = 0;
  for (int k = 0; k < 100; ++k) {
    truth.q.setConstant(0.01 * k);
    AllocationCounter counter;
    checksum += channel.Observe(k, 0.01 * k, truth).q.sum();
    seen += counter.count();
  }
  EXPECT_EQ(seen, 0);
  EXPECT_TRUE(std::isfinite(checksum));
}

INSTANTIATE_TEST_SUITE_P(Scenes, NoAllocationTest,
                         ::testing::Values("paper_scene.textproto", "shelves_scene.textproto",
                                           "paper_scene_6_robots.textproto"),
                         [](const auto& info) {
                           std::string name = info.param.substr(0, info.param.find('.'));
                           return name;
                         });

}  // namespace
}  // namespace caging

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  return RUN_ALL_TESTS();
}
