// Unit tests of the interval estimates (statistics.h) against hand and table values.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "caging/mission/statistics.h"

namespace caging {
namespace {

TEST(Statistics, WilsonIntervalHandValuesAndEdges) {
  // 7 of 10: Wilson 95 % = [0.3968, 0.8922] (Newcombe 1998, table I).
  const Interval a = WilsonInterval95(7, 10);
  EXPECT_NEAR(a.low, 0.3968, 1e-4);
  EXPECT_NEAR(a.high, 0.8922, 1e-4);
  // 0 of 10: [0, 0.2775]; 10 of 10: [0.7225, 1].
  EXPECT_EQ(WilsonInterval95(0, 10).low, 0.0);
  EXPECT_NEAR(WilsonInterval95(0, 10).high, 0.2775, 1e-4);
  EXPECT_NEAR(WilsonInterval95(10, 10).low, 0.7225, 1e-4);
  EXPECT_EQ(WilsonInterval95(10, 10).high, 1.0);
  for (long k = 0; k <= 200; ++k) {
    const Interval ci = WilsonInterval95(k, 200);
    EXPECT_LE(ci.low, k / 200.0);
    EXPECT_GE(ci.high, k / 200.0);
  }
  EXPECT_THROW(WilsonInterval95(1, 0), std::invalid_argument);
  EXPECT_THROW(WilsonInterval95(3, 2), std::invalid_argument);
}

TEST(Statistics, StudentQuantilesMatchTables) {
  EXPECT_NEAR(StudentT975(1), 12.706, 1e-3);
  EXPECT_NEAR(StudentT975(2), 4.303, 1e-3);
  EXPECT_NEAR(StudentT975(3), 3.182, 2e-3);
  EXPECT_NEAR(StudentT975(5), 2.571, 1e-3);
  EXPECT_NEAR(StudentT975(10), 2.228, 1e-3);
  EXPECT_NEAR(StudentT975(30), 2.042, 1e-3);
  EXPECT_NEAR(StudentT975(199), 1.972, 1e-3);
}

TEST(Statistics, MeanAndMedianIntervals) {
  const MeanEstimate e = EstimateMean({1, 2, 3, 4, 5});
  EXPECT_EQ(e.n, 5);
  EXPECT_DOUBLE_EQ(e.mean, 3);
  EXPECT_NEAR(e.mean_ci95.high - 3, 2.776 * std::sqrt(2.5 / 5), 2e-3);  // t_{0.975,4} = 2.776, s^2 = 2.5
  EXPECT_DOUBLE_EQ(e.median, 3);
  EXPECT_LE(e.median_ci95.low, 3);
  EXPECT_GE(e.median_ci95.high, 3);
  EXPECT_EQ(EstimateMean({}).n, 0);
  EXPECT_DOUBLE_EQ(EstimateMean({2, 4}).median, 3);
}

TEST(Statistics, VarianceOfABernoulliSample) {
  // 100 draws, 30 ones: s^2 = 0.3 * 0.7 * 100 / 99; m4 = p q (q^3 + p^3).
  std::vector<double> v(100, 0.0);
  for (int i = 0; i < 30; ++i) v[i] = 1;
  const VarianceEstimate e = EstimateVariance(v);
  EXPECT_NEAR(e.mean, 0.3, 1e-15);
  EXPECT_NEAR(e.variance, 0.21 * 100 / 99, 1e-12);
  const double m4 = 0.3 * 0.7 * (0.343 + 0.027);
  const double se = std::sqrt((m4 - 97.0 / 99.0 * e.variance * e.variance) / 100);
  EXPECT_NEAR(e.variance_ci95.high - e.variance, 1.959964 * se, 1e-6);
  EXPECT_LE(e.variance_ci95.low, e.variance);
  // A constant sample: variance 0, interval [0, 0].
  const VarianceEstimate c = EstimateVariance(std::vector<double>(50, 2.0));
  EXPECT_EQ(c.variance, 0);
  EXPECT_EQ(c.variance_ci95.high, 0);
}

}  // namespace
}  // namespace caging
