#include "sim/rng.h"

#include <cmath>
#include <vector>

#include <gtest/gtest.h>

namespace impasto::sim {
namespace {

// Sample mean and variance of n Poisson(μ) draws must match μ (both).  With n = 200000 the
// standard error of the mean is √(μ/n) and of the variance ≈ μ√(2/n) (for large μ); we allow
// 5 standard errors, so a correct generator fails with probability < 1e-6 and a generator
// off by 2 % in mean or 5 % in variance fails.
void CheckPoissonMoments(double mu, uint64_t seed) {
  Rng rng(seed, Stream::kCalib, 7, 3);
  const int n = 200000;
  double sum = 0.0, sum2 = 0.0;
  for (int i = 0; i < n; ++i) {
    const double k = static_cast<double>(rng.Poisson(mu));
    sum += k;
    sum2 += k * k;
  }
  const double mean = sum / n;
  const double var = sum2 / n - mean * mean;
  EXPECT_NEAR(mean, mu, 5.0 * std::sqrt(mu / n)) << "mu=" << mu;
  // Var of the sample variance for Poisson: (μ + 2μ²)/n (4th central moment μ + 3μ²).
  EXPECT_NEAR(var, mu, 5.0 * std::sqrt((mu + 2.0 * mu * mu) / n)) << "mu=" << mu;
}

TEST(Rng, PoissonMomentsMatchInEveryBranch) {
  CheckPoissonMoments(0.7, 1);     // inversion branch
  CheckPoissonMoments(9.5, 2);     // inversion branch, near the switch
  CheckPoissonMoments(10.5, 3);    // PTRS branch, near the switch
  CheckPoissonMoments(350.0, 4);
  CheckPoissonMoments(999.0, 6);    // PTRS just below the normal approximation
  CheckPoissonMoments(30000.0, 5);  // normal approximation
}

TEST(Rng, PoissonSmallMeanProbabilitiesMatchTheMassFunction) {
  // P(k) = e^−μ μ^k / k! for μ = 3; 200000 draws, each frequency within 5 standard errors.
  Rng rng(11, Stream::kCalib, 0, 0);
  const int n = 200000;
  std::vector<int> counts(20, 0);
  for (int i = 0; i < n; ++i) {
    const auto k = rng.Poisson(3.0);
    if (k < 20) ++counts[static_cast<size_t>(k)];
  }
  for (int k = 0; k < 8; ++k) {
    const double p = std::exp(-3.0 + k * std::log(3.0) - LogFactorial(k));
    EXPECT_NEAR(counts[static_cast<size_t>(k)] / double(n), p, 5.0 * std::sqrt(p * (1 - p) / n))
        << "k=" << k;
  }
}

TEST(Rng, LogFactorialMatchesLgammaAcrossTheTableAndStirlingSwitch) {
  // std::lgamma is the outside reference; 1e-10 relative covers Stirling's truncation.
  for (int k = 0; k < 200; ++k) {
    EXPECT_NEAR(LogFactorial(k), std::lgamma(k + 1.0), 1e-10 * (1.0 + std::lgamma(k + 1.0)));
  }
}

TEST(Rng, NormalHasUnitVarianceAndZeroMean) {
  Rng rng(5, Stream::kFrame, 1, 2);
  const int n = 200000;
  double sum = 0.0, sum2 = 0.0;
  for (int i = 0; i < n; ++i) {
    const double z = rng.Normal();
    sum += z;
    sum2 += z * z;
  }
  // Standard errors 1/√n for the mean and √(2/n) for the variance; 5 of each.
  EXPECT_NEAR(sum / n, 0.0, 5.0 / std::sqrt(n));
  EXPECT_NEAR(sum2 / n - (sum / n) * (sum / n), 1.0, 5.0 * std::sqrt(2.0 / n));
}

TEST(Rng, SameKeyGivesSameSequenceAndDifferentKeysDiffer) {
  Rng a(42, Stream::kFrame, 3, 17), b(42, Stream::kFrame, 3, 17);
  Rng c(42, Stream::kFrame, 3, 18), d(42, Stream::kWhite, 3, 17);
  for (int i = 0; i < 100; ++i) {
    const uint64_t va = a.NextU64();
    EXPECT_EQ(va, b.NextU64());
    EXPECT_NE(va, c.NextU64());
    EXPECT_NE(va, d.NextU64());
  }
}

}  // namespace
}  // namespace impasto::sim
