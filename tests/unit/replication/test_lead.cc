// Who leads among a role's replicas (replication/lead.h).
#include "replication/lead.h"

#include <gtest/gtest.h>

namespace caging::replication {
namespace {

// Leadership among replicas: the highest term leads, and of one term the lowest member number.
TEST(Lead, TheHighestTermLeadsAndOfOneTermTheLowestMember) {
  EXPECT_TRUE(Ahead({2, 2}, {1, 1}));   // a standby that took over leads its old leader
  EXPECT_FALSE(Ahead({1, 1}, {2, 2}));
  EXPECT_TRUE(Ahead({3, 1}, {2, 2}));   // the old leader that took over again in turn
  EXPECT_TRUE(Ahead({2, 1}, {2, 2}));   // two that took over from the same leader: the lower number
  EXPECT_FALSE(Ahead({2, 2}, {2, 1}));
  EXPECT_FALSE(Ahead({2, 1}, {2, 1}));  // nobody is ahead of itself
}

TEST(LeadFilter, TakesTheSamplesOfTheLeaderSeenLastAndNoneOfOneItReplaced) {
  LeadFilter filter;
  EXPECT_TRUE(filter.Accept({1, 1}));
  EXPECT_TRUE(filter.Accept({1, 1}));   // the same leader's next sample
  EXPECT_TRUE(filter.Accept({2, 2}));   // a takeover
  EXPECT_FALSE(filter.Accept({1, 1}));  // the one replaced, reporting on after it
  EXPECT_FALSE(filter.Accept({2, 3}));  // one of the same term, but behind
  EXPECT_TRUE(filter.Accept({2, 2}));
  EXPECT_TRUE(filter.Accept({3, 1}));
  EXPECT_FALSE(filter.Accept({2, 2}));
}

TEST(LeadFilter, TakesTheFirstSampleOfAnyLeader) {
  LeadFilter filter;
  EXPECT_TRUE(filter.Accept({0, 7}));  // a sample of a participant that never led (replay: term 0)
}

}  // namespace
}  // namespace caging::replication
