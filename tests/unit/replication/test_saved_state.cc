// What a participant keeps across its restarts (replication/saved_state.h): every record reads back what was
// saved, and values that are no such record are refused.
#include "replication/saved_state.h"

#include <gtest/gtest.h>

namespace caging::replication {
namespace {

TEST(SavedState, ARobotReadsBackItsPoseTwistAndTorques) {
  const SavedRobot robot{Eigen::Vector3d(1.5, -2.25, 0.125), Eigen::Vector3d(0.1, 0.2, -0.3),
                         Eigen::Vector3d(-4, 5, 6)};
  std::vector<double> values;
  robot.ToValues(&values);
  ASSERT_EQ(values.size(), SavedRobot::kValues);
  const std::optional<SavedRobot> back = SavedRobot::FromValues(values);
  ASSERT_TRUE(back);
  EXPECT_EQ(back->pose, robot.pose);
  EXPECT_EQ(back->twist, robot.twist);
  EXPECT_EQ(back->applied, robot.applied);
  values.pop_back();
  EXPECT_FALSE(SavedRobot::FromValues(values));
}

TEST(SavedState, TheObjectReadsBackItsPosition) {
  std::vector<double> values;
  SavedObject{Eigen::Vector2d(3.5, -1)}.ToValues(&values);
  ASSERT_TRUE(SavedObject::FromValues(values));
  EXPECT_EQ(SavedObject::FromValues(values)->position, Eigen::Vector2d(3.5, -1));
  EXPECT_FALSE(SavedObject::FromValues({1.0}));
}

SavedMission SomeMission() {
  SavedMission m;
  m.outcome.steps = 3002;
  m.outcome.phase = PhaseId::kManipulation;
  m.outcome.entry_times_s[0] = 0.0;
  m.outcome.entry_times_s[1] = 15.25;
  m.outcome.entry_times_s[2] = 19.5;
  m.outcome.parking_slots = {2, 0, 1};
  m.decided = PhaseId::kWaiting;
  m.term = 3;
  m.saved_unix_s = 1.8e9 + 0.5;
  return m;
}

TEST(SavedState, TheMissionReadsBackItsProgressTermAndTime) {
  const SavedMission m = SomeMission();
  std::vector<double> values;
  m.ToValues(&values);
  ASSERT_EQ(values.size(), SavedMission::Values(3));
  const std::optional<SavedMission> back = SavedMission::FromValues(values, 3);
  ASSERT_TRUE(back);
  EXPECT_EQ(back->outcome.steps, 3002);
  EXPECT_EQ(back->outcome.phase, PhaseId::kManipulation);
  EXPECT_EQ(back->decided, PhaseId::kWaiting);
  for (int p = 0; p <= kPhaseCount; ++p) EXPECT_EQ(back->outcome.entry_times_s[p], m.outcome.entry_times_s[p]) << p;
  EXPECT_EQ(back->outcome.parking_slots, m.outcome.parking_slots);
  EXPECT_EQ(back->term, 3u);
  EXPECT_EQ(back->saved_unix_s, m.saved_unix_s);
}

TEST(SavedState, ValuesThatAreNoMissionOfTheTeamAreRefused) {
  std::vector<double> values;
  SomeMission().ToValues(&values);
  EXPECT_FALSE(SavedMission::FromValues(values, 4)) << "a team of another size";
  const auto with = [&](size_t k, double v) {
    std::vector<double> changed = values;
    changed[k] = v;
    return SavedMission::FromValues(changed, 3);
  };
  EXPECT_FALSE(with(0, -1)) << "a negative step";
  EXPECT_FALSE(with(0, 2.5)) << "a step that is not whole";
  EXPECT_FALSE(with(1, kPhaseCount + 1)) << "a phase that is none";
  EXPECT_FALSE(with(2, -1)) << "a decided phase that is none";
  EXPECT_FALSE(with(3 + kPhaseCount + 1, 3)) << "a parking slot not of the team";
  EXPECT_FALSE(with(values.size() - 2, -1)) << "a negative term";
  EXPECT_TRUE(with(3 + kPhaseCount, -1)) << "the done phase not entered";
}

}  // namespace
}  // namespace caging::replication
