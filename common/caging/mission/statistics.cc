#include "caging/mission/statistics.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace caging {

namespace {
constexpr double kZ975 = 1.959963984540054;  // the standard normal's 0.975 quantile
}  // namespace

Interval WilsonInterval95(long successes, long trials) {
  if (trials <= 0 || successes < 0 || successes > trials) {
    throw std::invalid_argument("WilsonInterval95: need 0 <= successes <= trials, trials > 0");
  }
  const double n = static_cast<double>(trials);
  const double p = successes / n;
  const double z2 = kZ975 * kZ975;
  const double centre = (p + z2 / (2 * n)) / (1 + z2 / n);
  const double half = kZ975 / (1 + z2 / n) * std::sqrt(p * (1 - p) / n + z2 / (4 * n * n));
  // Round-off must not push an end past the proportion it brackets (at p = 0 or 1 the end is exact).
  return {std::min(p, std::max(0.0, centre - half)), std::max(p, std::min(1.0, centre + half))};
}

double StudentT975(long dof) {
  if (dof < 1) throw std::invalid_argument("StudentT975: dof must be >= 1");
  // Exact to the digits shown for the small counts, where the expansion is poorest.
  static constexpr double kSmall[] = {12.706204736174698, 4.302652729749464, 3.182446305284263, 2.776445105197799,
                                      2.570581835636314,  2.446911848791681, 2.364624251010299, 2.306004135204166,
                                      2.262157162798205,  2.228138851986274};
  if (dof <= 10) return kSmall[dof - 1];
  const double z = kZ975, v = static_cast<double>(dof);
  const double z3 = z * z * z, z5 = z3 * z * z, z7 = z5 * z * z, z9 = z7 * z * z;
  return z + (z3 + z) / (4 * v) + (5 * z5 + 16 * z3 + 3 * z) / (96 * v * v) +
         (3 * z7 + 19 * z5 + 17 * z3 - 15 * z) / (384 * v * v * v) +
         (79 * z9 + 776 * z7 + 1482 * z5 - 1920 * z3 - 945 * z) / (92160 * v * v * v * v);
}

MeanEstimate EstimateMean(std::vector<double> values) {
  MeanEstimate e;
  e.n = static_cast<long>(values.size());
  if (e.n == 0) return e;
  double sum = 0;
  for (double v : values) sum += v;
  e.mean = sum / e.n;
  e.mean_ci95 = {e.mean, e.mean};
  if (e.n >= 2) {
    double ss = 0;
    for (double v : values) ss += (v - e.mean) * (v - e.mean);
    const double half = StudentT975(e.n - 1) * std::sqrt(ss / (e.n - 1) / e.n);
    e.mean_ci95 = {e.mean - half, e.mean + half};
  }
  std::sort(values.begin(), values.end());
  e.median = e.n % 2 ? values[e.n / 2] : 0.5 * (values[e.n / 2 - 1] + values[e.n / 2]);
  // Ranks (1-based) j < k with P(X_(j) <= median <= X_(k)) ~ 0.95: the count below the median is Binomial(n, 1/2).
  const double half_width = 0.5 * kZ975 * std::sqrt(static_cast<double>(e.n));
  const long j = std::max(1L, static_cast<long>(std::floor(0.5 * e.n - half_width)));
  const long k = std::min(e.n, static_cast<long>(std::ceil(0.5 * e.n + 1 + half_width)));
  e.median_ci95 = {std::min(values[j - 1], e.median), std::max(values[k - 1], e.median)};
  return e;
}

VarianceEstimate EstimateVariance(const std::vector<double>& values) {
  VarianceEstimate e;
  const double n = static_cast<double>(values.size());
  if (values.empty()) return e;
  double sum = 0;
  for (double v : values) sum += v;
  e.mean = sum / n;
  if (values.size() < 2) return e;
  double m2 = 0, m4 = 0;
  for (double v : values) {
    const double d = (v - e.mean) * (v - e.mean);
    m2 += d;
    m4 += d * d;
  }
  e.variance = m2 / (n - 1);
  e.variance_ci95 = {e.variance, e.variance};
  if (values.size() >= 4) {
    m4 /= n;
    const double s4 = e.variance * e.variance;
    const double se = std::sqrt(std::max(0.0, (m4 - (n - 3) / (n - 1) * s4) / n));
    e.variance_ci95 = {std::max(0.0, e.variance - kZ975 * se), e.variance + kZ975 * se};
  }
  return e;
}

}  // namespace caging
