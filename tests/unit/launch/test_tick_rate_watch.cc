// The launcher's watch on a lockstep mission's rate (services/launch/tick_rate_watch.h).
#include "tick_rate_watch.h"

#include <gtest/gtest.h>

namespace caging {
namespace {

using Clock = TickRateWatch::Clock;
using std::chrono::milliseconds;

// Feeds the watch every 10 ms for `duration` at `ticks_per_s`, going on from where it was; returns the first answer.
struct Feed {
  TickRateWatch watch;
  Clock::time_point now = Clock::time_point{} + std::chrono::hours(1);
  double ticks = 0;
  std::optional<TickRateWatch::Slowdown> Run(milliseconds duration, double ticks_per_s) {
    std::optional<TickRateWatch::Slowdown> first;
    for (milliseconds t{0}; t < duration; t += milliseconds(10)) {
      now += milliseconds(10);
      ticks += ticks_per_s * 0.01;
      const auto answer = watch.Observe(now, static_cast<std::uint64_t>(ticks));
      if (answer && !first) first = answer;
    }
    return first;
  }
};

TEST(TickRateWatch, ASteadyMissionIsNeverSlow) {
  Feed feed;
  EXPECT_FALSE(feed.Run(milliseconds(10000), 5000));
}

TEST(TickRateWatch, AMissionTenTimesSlowerForHalfASecondIsSlowAndSaysHowMuch) {
  Feed feed;
  EXPECT_FALSE(feed.Run(milliseconds(1000), 5000));
  EXPECT_FALSE(feed.Run(milliseconds(250), 500)) << "one slow window is not enough";
  const auto slow = feed.Run(milliseconds(300), 500);
  ASSERT_TRUE(slow);
  EXPECT_NEAR(slow->fastest_ticks_per_s, 5000, 250);
  EXPECT_NEAR(slow->now_ticks_per_s, 500, 50);
  EXPECT_FALSE(feed.Run(milliseconds(2000), 500)) << "once said, the slower rate is the one to fall from";
  EXPECT_FALSE(feed.Run(milliseconds(1000), 5000));
  EXPECT_TRUE(feed.Run(milliseconds(600), 1000)) << "fallen again from the rate that came back";
}

TEST(TickRateWatch, AStallOrAThirdSlowerIsNotASlowdown) {
  Feed feed;
  EXPECT_FALSE(feed.Run(milliseconds(1000), 5000));
  EXPECT_FALSE(feed.Run(milliseconds(50), 0));  // the host stopped for 50 ms
  EXPECT_FALSE(feed.Run(milliseconds(3000), 3300));
}

TEST(TickRateWatch, TwoSlowWindowsMustComeInARow) {
  Feed feed;
  EXPECT_FALSE(feed.Run(milliseconds(1000), 5000));
  for (int k = 0; k < 5; ++k) {
    EXPECT_FALSE(feed.Run(milliseconds(250), 500));
    EXPECT_FALSE(feed.Run(milliseconds(250), 5000));
  }
}

}  // namespace
}  // namespace caging
