#include "sim/rng.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>

namespace impasto::sim {
namespace {

inline uint64_t Rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }

// ln k! for k = 0..15, computed at compile time from the products (exact to double).
constexpr std::array<double, 16> MakeSmallLogFactorials() {
  std::array<double, 16> t{};
  double f = 1.0;
  for (int k = 0; k < 16; ++k) {
    if (k > 0) f *= k;
    t[static_cast<size_t>(k)] = f;  // ln taken at run time: std::log is not constexpr in C++20
  }
  return t;
}
constexpr std::array<double, 16> kSmallFactorials = MakeSmallLogFactorials();

}  // namespace

Rng::Rng(uint64_t seed, Stream stream, uint32_t index, uint32_t row) {
  uint64_t z = Mix64(seed);
  z = Mix64(z ^ (static_cast<uint64_t>(stream) << 32 | index));
  z = Mix64(z ^ (static_cast<uint64_t>(row) * 0xD1B54A32D192ED03ull));
  for (auto& w : s_) {
    z = Mix64(z);
    w = z;
  }
  // xoshiro must not start from the all-zero state; Mix64 of distinct inputs makes that
  // astronomically unlikely, but keep the invariant explicit.
  if ((s_[0] | s_[1] | s_[2] | s_[3]) == 0) s_[0] = 1;
}

uint64_t Rng::NextU64() {
  const uint64_t result = Rotl(s_[1] * 5, 7) * 9;
  const uint64_t t = s_[1] << 17;
  s_[2] ^= s_[0];
  s_[3] ^= s_[1];
  s_[1] ^= s_[2];
  s_[0] ^= s_[3];
  s_[2] ^= t;
  s_[3] = Rotl(s_[3], 45);
  return result;
}

double Rng::Uniform() {
  // 53 random bits, offset by half a step so the result lies in (0, 1).
  return (static_cast<double>(NextU64() >> 11) + 0.5) * 0x1.0p-53;
}

double Rng::Normal() {
  if (has_spare_) {
    has_spare_ = false;
    return spare_normal_;
  }
  // Marsaglia's polar method (Marsaglia & Bray 1964): two independent normals per accepted
  // point of the unit disc, one log and one sqrt, no trigonometry.
  double u, v, s;
  do {
    u = 2.0 * Uniform() - 1.0;
    v = 2.0 * Uniform() - 1.0;
    s = u * u + v * v;
  } while (s >= 1.0 || s == 0.0);
  const double f = std::sqrt(-2.0 * std::log(s) / s);
  spare_normal_ = v * f;
  has_spare_ = true;
  return u * f;
}

int64_t Rng::Poisson(double mean) {
  if (!(mean > 0.0)) return 0;
  if (mean >= kPoissonNormalAbove) {
    // Normal approximation N(μ, μ) rounded to an integer: its skewness error is 1/√μ ≤ 0.03
    // and its excess-kurtosis error 1/μ ≤ 0.001, far below what a 9-frame stack can detect,
    // at a tenth of the cost of PTRS (24 MP stacks draw over 10^9 of these).
    return static_cast<int64_t>(std::max(0.0, std::nearbyint(mean + std::sqrt(mean) * Normal())));
  }
  if (mean < 10.0) {
    // Inversion by sequential search (Devroye 1986, §X.3.3): P(0) = e^−μ,
    // P(k) = P(k−1)·μ/k; exact, and cheap for small μ.
    const double u = Uniform();
    double p = std::exp(-mean);
    double cdf = p;
    int64_t k = 0;
    while (u > cdf && k < 1000) {
      ++k;
      p *= mean / static_cast<double>(k);
      cdf += p;
    }
    return k;
  }
  // Transformed rejection with squeeze, "PTRS" (W. Hörmann, "The transformed rejection method
  // for generating Poisson random variables", Insurance: Mathematics and Economics 12, 1993,
  // constants from its Table/§3).  Exact for μ ≥ 10, constant expected time.
  const double slam = std::sqrt(mean);
  const double loglam = std::log(mean);
  const double b = 0.931 + 2.53 * slam;
  const double a = -0.059 + 0.02483 * b;
  const double inv_alpha = 1.1239 + 1.1328 / (b - 3.4);
  const double vr = 0.9277 - 3.6224 / (b - 2.0);
  for (;;) {
    const double u = Uniform() - 0.5;
    const double v = Uniform();
    const double us = 0.5 - std::fabs(u);
    const auto k = static_cast<int64_t>(std::floor((2.0 * a / us + b) * u + mean + 0.43));
    if (us >= 0.07 && v <= vr) return k;
    if (k < 0 || (us < 0.013 && v > us)) continue;
    if (std::log(v) + std::log(inv_alpha) - std::log(a / (us * us) + b) <=
        -mean + static_cast<double>(k) * loglam - LogFactorial(k)) {
      return k;
    }
  }
}

double LogFactorial(int64_t k) {
  if (k < 16) return std::log(kSmallFactorials[static_cast<size_t>(k < 0 ? 0 : k)]);
  // Stirling's series (Abramowitz & Stegun 6.1.41) for ln Γ(k+1); at k ≥ 16 the first
  // omitted term is below 1/(1680 k^7) < 1e-11.
  const double x = static_cast<double>(k);
  const double inv = 1.0 / x;
  const double inv2 = inv * inv;
  return x * std::log(x) - x + 0.5 * std::log(2.0 * std::numbers::pi * x) +
         inv * (1.0 / 12.0 - inv2 * (1.0 / 360.0 - inv2 / 1260.0));
}

}  // namespace impasto::sim
