#include "spectral/spectrum.h"

#include <cmath>
#include <limits>

#include <gtest/gtest.h>

namespace impasto::spectral {
namespace {

TEST(SpectralGrid, CanonicalIs400To700At5nmWith61Samples) {
  EXPECT_EQ(kCanonicalGrid.count, 61);
  EXPECT_DOUBLE_EQ(kCanonicalGrid.end_nm(), 700.0);
  EXPECT_DOUBLE_EQ(kCanonicalGrid.WavelengthNm(32), 560.0);
}

// Closed form: Σ_{i=0}^{60} λ_i · 1 · Δλ with λ_i = 400 + 5i is 5 · 61 · 550 = 167750 nm².
// Tolerance 1e-9 relative: 61 additions of exact small integers are exact in doubles.
TEST(Integrate, IsTheRectangleSumTimesFiveNm) {
  Spectrum wl;
  for (int i = 0; i < kNumSamples; ++i) wl[i] = kCanonicalGrid.WavelengthNm(i);
  EXPECT_NEAR(Integrate(wl, Spectrum::Constant(1.0)), 167750.0, 1e-9 * 167750.0);
  EXPECT_NEAR(Integrate(wl, Spectrum::Constant(2.0), Spectrum::Constant(0.5)), 167750.0,
              1e-9 * 167750.0);
}

TEST(Spectrum, ArithmeticIsElementwise) {
  Spectrum a = Spectrum::Constant(2.0);
  a[3] = 5.0;
  const Spectrum b = Spectrum::Constant(3.0);
  EXPECT_DOUBLE_EQ((a + b)[3], 8.0);
  EXPECT_DOUBLE_EQ((a - b)[0], -1.0);
  EXPECT_DOUBLE_EQ((a * b)[3], 15.0);
  EXPECT_DOUBLE_EQ((2.0 * a)[3], 10.0);
  EXPECT_DOUBLE_EQ((a * 0.5)[0], 1.0);
  EXPECT_DOUBLE_EQ(a.Max(), 5.0);
  EXPECT_DOUBLE_EQ(a.Min(), 2.0);
}

TEST(Spectrum, AllFiniteDetectsNanAndInf) {
  Spectrum a = Spectrum::Constant(1.0);
  EXPECT_TRUE(a.AllFinite());
  a[60] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(a.AllFinite());
  a[60] = std::numeric_limits<double>::infinity();
  EXPECT_FALSE(a.AllFinite());
}

}  // namespace
}  // namespace impasto::spectral
