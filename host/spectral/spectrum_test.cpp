#include "spectral/spectrum.h"

#include <cmath>
#include <limits>

#include <gtest/gtest.h>

#include "spectral/resample.h"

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


// A smooth test spectrum: a Gaussian band at 550 nm, σ = 40 nm, on a floor.
double Smooth(double wl_nm) {
  return 0.2 + 0.7 * std::exp(-0.5 * std::pow((wl_nm - 550.0) / 40.0, 2));
}

std::vector<double> Grid(double start, double end, double step) {
  std::vector<double> out;
  for (double w = start; w <= end + 1e-9; w += step) out.push_back(w);
  return out;
}

std::vector<double> Sample(const std::vector<double>& wl, double (*f)(double)) {
  std::vector<double> v;
  for (double w : wl) v.push_back(f(w));
  return v;
}

double MaxErrorOnCanonical(const Spectrum& s, double (*f)(double)) {
  double err = 0;
  for (int i = 0; i < kNumSamples; ++i) {
    err = std::max(err, std::abs(s[i] - f(kCanonicalGrid.WavelengthNm(i))));
  }
  return err;
}

// 1 nm (360-830) and 5 nm (380-780) sources hold every canonical wavelength: point sampling
// must return those samples unchanged (tolerance 0: no arithmetic is done on them).
TEST(ResampleToCanonical, PointSamplesGridsThatHoldTheCanonicalWavelengths) {
  for (const auto& wl : {Grid(360, 830, 1), Grid(380, 780, 5)}) {
    auto s = ResampleToCanonical(wl, Sample(wl, Smooth), "test");
    ASSERT_TRUE(s.ok()) << s.error().ToString();
    EXPECT_EQ(MaxErrorOnCanonical(*s, Smooth), 0.0);
  }
}

// 10 nm sources (380-730 and 400-720, the grids) go through Sprague.  For this band
// (σ = 40 nm, four samples per σ) the error measured with colour-science's Sprague is 1.1e-5
// (380-730) and 2.4e-5 (400-720, boundary extension); linear interpolation would be 5.3e-3.
// Tolerance 5e-5 sits between the two.
TEST(ResampleToCanonical, SpragueOnTenNanometreGridsIsAccurate) {
  for (const auto& wl : {Grid(380, 730, 10), Grid(400, 720, 10)}) {
    auto s = ResampleToCanonical(wl, Sample(wl, Smooth), "test");
    ASSERT_TRUE(s.ok()) << s.error().ToString();
    EXPECT_LT(MaxErrorOnCanonical(*s, Smooth), 5e-5);
  }
}

// Sprague's quintic is built from 5-point derivative estimates, exact for polynomials up to
// degree 4 away from the ends; at the ends (CIE 167 extension) lines are still exact.
// Tolerances: 1e-9 (rounding of ~1e8-sized intermediate terms).
double Quartic(double w) {
  const double x = (w - 550.0) / 100.0;
  return 1.0 + x - 0.5 * x * x + 0.3 * x * x * x - 0.2 * x * x * x * x;
}
double Line(double w) { return 0.3 + 0.002 * (w - 400.0); }

TEST(ResampleToCanonical, SpragueReproducesQuarticsInsideAndLinesEverywhere) {
  const auto wl = Grid(380, 730, 10);
  auto q = ResampleToCanonical(wl, Sample(wl, Quartic), "test");
  ASSERT_TRUE(q.ok());
  EXPECT_LT(MaxErrorOnCanonical(*q, Quartic), 1e-9);
  const auto edge = Grid(400, 700, 10);
  auto l = ResampleToCanonical(edge, Sample(edge, Line), "test");
  ASSERT_TRUE(l.ok());
  EXPECT_LT(MaxErrorOnCanonical(*l, Line), 1e-9);
}

// Non-uniform grids are interpolated linearly: lines exactly, and a midpoint is the mean.
TEST(ResampleToCanonical, NonUniformGridsInterpolateLinearly) {
  const std::vector<double> wl = {395, 401, 430, 431, 500, 603, 650, 702};
  auto l = ResampleToCanonical(wl, Sample(wl, Line), "test");
  ASSERT_TRUE(l.ok()) << l.error().ToString();
  EXPECT_LT(MaxErrorOnCanonical(*l, Line), 1e-12);
  const std::vector<double> two = {390, 410, 420, 700, 705};
  const std::vector<double> v = {0, 1, 3, 5, 0};
  auto s = ResampleToCanonical(two, v, "test");
  ASSERT_TRUE(s.ok());
  EXPECT_DOUBLE_EQ((*s)[0], 0.5);  // 400 nm: halfway between 0 at 390 and 1 at 410
  EXPECT_DOUBLE_EQ((*s)[3], 2.0);  // 415 nm: halfway between 1 at 410 and 3 at 420
}

TEST(ResampleToCanonical, ANarrowGridIsAnErrorUnlessHoldingEndsIsAllowed) {
  const auto wl = Grid(420, 700, 5);
  const auto v = Sample(wl, Smooth);
  auto strict = ResampleToCanonical(wl, v, "lamp.csv:2");
  ASSERT_FALSE(strict.ok());
  EXPECT_EQ(strict.error().code, ErrorCode::kOutOfRange);
  EXPECT_EQ(strict.error().where, "lamp.csv:2");
  EXPECT_NE(strict.error().message.find("420 nm"), std::string::npos) << strict.error().message;

  ResampleOptions hold{OutOfRange::kHoldEnds, 10.0};
  EXPECT_FALSE(ResampleToCanonical(wl, v, "lamp", hold).ok());  // 20 nm gap > 10 nm
  const auto near = Grid(405, 695, 5);
  auto held = ResampleToCanonical(near, Sample(near, Smooth), "lamp", hold);
  ASSERT_TRUE(held.ok()) << held.error().ToString();
  EXPECT_EQ((*held)[0], Smooth(405));
  EXPECT_EQ((*held)[60], Smooth(695));
}

TEST(ResampleToCanonical, RejectsNanNonMonotonicAndMismatchedInput) {
  const auto wl = Grid(380, 780, 5);
  auto v = Sample(wl, Smooth);
  v[10] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(ResampleToCanonical(wl, v, "t").ok());
  auto bad_wl = wl;
  std::swap(bad_wl[5], bad_wl[6]);
  auto r = ResampleToCanonical(bad_wl, Sample(wl, Smooth), "t");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("strictly increasing"), std::string::npos);
  EXPECT_FALSE(ResampleToCanonical(wl, std::vector<double>(3, 1.0), "t").ok());
}

// Round trips.  Canonical -> 1 nm -> canonical is the identity (the 5 nm points are kept).
// Canonical -> 10 nm (every other sample) -> canonical loses the odd samples; Sprague brings
// them back within 5e-5 for the σ = 40 nm band (2.4e-5 measured), the even ones exactly.
TEST(ResampleRoundTrip, ThereAndBackAgain) {
  Spectrum s;
  for (int i = 0; i < kNumSamples; ++i) s[i] = Smooth(kCanonicalGrid.WavelengthNm(i));
  const auto fine = Grid(400, 700, 1);
  auto up = ResampleFromCanonical(s, fine);
  ASSERT_TRUE(up.ok());
  auto back = ResampleToCanonical(fine, *up, "t");
  ASSERT_TRUE(back.ok());
  for (int i = 0; i < kNumSamples; ++i) EXPECT_EQ((*back)[i], s[i]);

  const auto coarse = Grid(400, 700, 10);
  auto down = ResampleFromCanonical(s, coarse);
  ASSERT_TRUE(down.ok());
  auto again = ResampleToCanonical(coarse, *down, "t");
  ASSERT_TRUE(again.ok());
  for (int i = 0; i < kNumSamples; ++i) {
    if (i % 2 == 0) {
      EXPECT_EQ((*again)[i], s[i]);
    }
    EXPECT_NEAR((*again)[i], s[i], 5e-5) << kCanonicalGrid.WavelengthNm(i);
  }
  EXPECT_FALSE(ResampleFromCanonical(s, Grid(380, 700, 10)).ok());  // 380 is outside
}

}  // namespace
}  // namespace impasto::spectral
