// The faults' clock of a realtime mission (services/launch/mission_clock.h).
#include "mission_clock.h"

#include <gtest/gtest.h>

namespace caging {
namespace {

using Clock = MissionClock::Clock;
using std::chrono::milliseconds;

constexpr double kPeriod = 0.01;
const Clock::time_point kStart = Clock::time_point{} + std::chrono::hours(1);

TEST(MissionClock, StartsWithTheFirstStatusAndCountsFromTheMissionsFirstPeriod) {
  MissionClock clock(kPeriod);
  EXPECT_FALSE(clock.started());
  EXPECT_EQ(clock.At(kStart + milliseconds(500)), 0);
  EXPECT_FALSE(clock.SentAt(1));
  // The recorder's first status is of tick 3 (it missed the first ones), 1 ms after it was due.
  clock.ObserveStatus(3, kStart + milliseconds(31));
  ASSERT_TRUE(clock.started());
  EXPECT_NEAR(clock.At(kStart + milliseconds(10001)), 10.0, 1e-9);
}

// The launcher did not run for 70 ms when the first status came: the statuses after it, on time, put the clock
// back to the mission's own, and a fault at 10 s is injected at the mission's tick 1000, not 1007.
TEST(MissionClock, AFirstStatusThatCameLateDoesNotPutTheClockBehindTheMission) {
  MissionClock clock(kPeriod);
  clock.ObserveStatus(0, kStart + milliseconds(71));
  EXPECT_NEAR(clock.At(kStart + milliseconds(10071)), 10.0, 1e-9) << "the only bound so far";
  for (std::uint64_t tick = 1; tick <= 100; ++tick) {
    clock.ObserveStatus(tick, kStart + milliseconds(10 * tick + 1));
  }
  EXPECT_NEAR(clock.At(kStart + milliseconds(10001)), 10.0, 1e-9);
}

// Late statuses (a stalled coordinator, a takeover's back-filled periods, a period reported again) say nothing of
// the start: the clock keeps to the wall's.
TEST(MissionClock, LateStatusesDoNotMoveIt) {
  MissionClock clock(kPeriod);
  for (std::uint64_t tick = 0; tick < 100; ++tick) clock.ObserveStatus(tick, kStart + milliseconds(10 * tick + 1));
  clock.ObserveStatus(100, kStart + milliseconds(1200));
  clock.ObserveStatus(50, kStart + milliseconds(1200));
  EXPECT_NEAR(clock.At(kStart + milliseconds(2001)), 2.0, 1e-9);
}

// A coordinator restarted from its state file counts its ticks from the system clock: after a step of that clock
// its ticks may run ahead of the wall. Past the first second the faults' clock keeps to the wall's.
TEST(MissionClock, StatusesAheadOfTheWallAfterTheFirstSecondDoNotMoveIt) {
  MissionClock clock(kPeriod);
  for (std::uint64_t tick = 0; tick <= 100; ++tick) clock.ObserveStatus(tick, kStart + milliseconds(10 * tick + 1));
  clock.ObserveStatus(1300, kStart + milliseconds(3001));  // 10 s ahead
  EXPECT_NEAR(clock.At(kStart + milliseconds(5001)), 5.0, 1e-9);
}

TEST(MissionClock, ASamplesStampIsReadOnIt) {
  MissionClock clock(kPeriod);
  clock.ObserveStatus(0, kStart);
  const auto stamp = static_cast<std::uint64_t>(
      std::chrono::duration_cast<std::chrono::nanoseconds>((kStart + milliseconds(2500)).time_since_epoch()).count());
  ASSERT_TRUE(clock.SentAt(stamp));
  EXPECT_NEAR(*clock.SentAt(stamp), 2.5, 1e-9);
  EXPECT_FALSE(clock.SentAt(0)) << "no stamp";
}

}  // namespace
}  // namespace caging
