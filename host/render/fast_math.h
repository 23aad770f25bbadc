// Branch-free scalar helpers of the fast path's vector loops (fast_ortho.cpp, fast_view.cpp),
// written so GCC vectorises the loops that inline them.
#pragma once

#include <bit>
#include <cstdint>

#include "render/fast_simd.h"

namespace impasto::render::fast {

// e^x for x in [−100, 0], branch-free (no libm call in the row loop): x = k ln2 + r with
// |r| ≤ ln2/2 (Cody–Waite split of ln 2 into a 22-bit head and its tail), e^r by its Taylor
// series to r⁸ (remainder ≤ e^0.347 · 0.347⁹/9! < 3e-10 relative: 200 times below a float
// ulp, and the frame is float), 2^k built in the exponent field.  k ≥ −145, so 2^k is a
// normal double.
IMPASTO_CLONE_INLINE double ExpNonPositive(double x) {
  constexpr double kLog2e = 1.4426950408889634074;
  constexpr double kLn2Hi = 0.693145751953125;          // 22 significant bits
  constexpr double kLn2Lo = 1.42860682030941723212e-6;  // ln 2 − kLn2Hi
  constexpr double kShifter = 6755399441055744.0;       // 1.5 · 2^52: rounds to an integer
  const double kd = x * kLog2e + kShifter;
  const double k = kd - kShifter;
  const double r = (x - k * kLn2Hi) - k * kLn2Lo;
  double p = 1.0 / 40320.0;  // 1/8!
  p = p * r + 1.0 / 5040.0;
  p = p * r + 1.0 / 720.0;
  p = p * r + 1.0 / 120.0;
  p = p * r + 1.0 / 24.0;
  p = p * r + 1.0 / 6.0;
  p = p * r + 0.5;
  p = p * r + 1.0;
  p = p * r + 1.0;
  // The low bits of kd hold k in two's complement; add the bias and move it to the exponent.
  const uint64_t bits = (std::bit_cast<uint64_t>(kd) + 1023u) << 52;
  return p * std::bit_cast<double>(bits);
}

// Selects, which GCC if-converts into vector min/max (std::min returns a reference).
IMPASTO_CLONE_INLINE double Min(double a, double b) { return a < b ? a : b; }
IMPASTO_CLONE_INLINE double Max(double a, double b) { return a > b ? a : b; }

}  // namespace impasto::render::fast
