// Interval estimates for the experiment's Monte Carlo figures (docs/experiment.md gives the formulas).
#pragma once

#include <vector>

namespace caging {

struct Interval {
  double low = 0, high = 0;
};

// The 95 % Wilson score interval of a binomial proportion, successes out of trials (trials > 0). It stays inside
// [0, 1] and contains successes / trials, also at 0 and at trials, where the normal interval collapses.
Interval WilsonInterval95(long successes, long trials);

// The 0.975 quantile of Student's t with `dof` degrees of freedom (dof >= 1): tabulated for dof <= 10, a
// Cornish-Fisher expansion beyond (error below 1e-4 there).
double StudentT975(long dof);

struct MeanEstimate {
  long n = 0;
  double mean = 0;
  Interval mean_ci95;    // mean -+ t_{0.975, n-1} s / sqrt(n); the mean itself when n < 2
  double median = 0;
  Interval median_ci95;  // distribution-free: order statistics at ranks n/2 -+ 0.98 sqrt(n) (binomial, normal approx.)
};
// Of a sample (n may be 0: all zero).
MeanEstimate EstimateMean(std::vector<double> values);

struct VarianceEstimate {
  double mean = 0;
  double variance = 0;   // unbiased sample variance
  Interval variance_ci95;  // s^2 -+ 1.96 se(s^2), se^2 = (m4 - (n-3)/(n-1) s^4) / n, clipped at 0 (n >= 4)
};
VarianceEstimate EstimateVariance(const std::vector<double>& values);

}  // namespace caging
