#include <cmath>
#include <numbers>

#include <gtest/gtest.h>

#include "spectral/chromaticity.h"
#include "spectral/colour.h"
#include "spectral/test_util.h"

namespace impasto::spectral {
namespace {

// Round trip XYZ -> Lab -> XYZ over a lattice that crosses the cube-root/linear knee of
// f(t) at t = 216/24389 on every axis.  Tolerance 1e-12 relative + 1e-15: both branches are
// inverted exactly, so only rounding is left.
TEST(Lab, RoundTripsThroughXyzOnBothSidesOfTheKnee) {
  const Xyz white = WhiteD65();
  for (double x : {0.0, 0.001, 0.008, 0.009, 0.2, 0.9, 1.2}) {
    for (double y : {0.0, 0.004, 0.00885, 0.00886, 0.18, 1.0}) {
      for (double z : {0.0, 0.002, 0.5, 1.1}) {
        const Xyz xyz(x, y, z);
        const Xyz back = LabToXyz(XyzToLab(xyz, white), white);
        EXPECT_NEAR((back - xyz).norm(), 0.0, 1e-12 * xyz.norm() + 1e-15)
            << x << " " << y << " " << z;
      }
    }
  }
}

// Closed forms from CIE 15:2004 §8.2.1: the white is (100, 0, 0); a neutral at Y = 0.18 has
// L* = 116·0.18^(1/3) − 16 = 49.4961; Y = 0.001 is on the linear branch, L* = 903.296·Y.
TEST(Lab, MatchesClosedFormsForNeutrals) {
  const Xyz white = WhiteD50();
  const Lab w = XyzToLab(white, white);
  EXPECT_NEAR(w[0], 100.0, 1e-12);
  EXPECT_NEAR(w[1], 0.0, 1e-12);
  EXPECT_NEAR(w[2], 0.0, 1e-12);
  EXPECT_NEAR(XyzToLab(0.18 * white, white)[0], 116.0 * std::cbrt(0.18) - 16.0, 1e-12);
  EXPECT_NEAR(XyzToLab(0.001 * white, white)[0], 24389.0 / 27.0 * 0.001, 1e-12);
}

// xyY: a round trip, and black maps to the D65 chromaticity (x, y of CIE 15 Table T.3,
// 0.31272, 0.32903 to 5 decimals) with Y = 0 instead of 0/0.
TEST(Xyy, RoundTripsAndKeepsBlackFinite) {
  const Xyz xyz(0.3, 0.4, 0.2);
  const Eigen::Vector3d xyy = XyzToXyy(xyz);
  EXPECT_NEAR(xyy[0], 0.3 / 0.9, 1e-15);
  EXPECT_NEAR((XyyToXyz(xyy) - xyz).norm(), 0.0, 1e-15);
  const Eigen::Vector3d black = XyzToXyy(Xyz::Zero());
  EXPECT_NEAR(black[0], 0.31272, 1e-5);
  EXPECT_NEAR(black[1], 0.32903, 1e-5);
  EXPECT_EQ(black[2], 0.0);
  EXPECT_TRUE(XyyToXyz(Eigen::Vector3d(0.3, 0.0, 0.0)).allFinite());
}

// k = 1 / Σ E ȳ Δλ makes the perfect diffuser Y = 1 under any illuminant (CIE 15 §7.1), and a
// reflectance of 0.5 everywhere halves X, Y and Z (linearity).  Tolerance 1e-14.
TEST(Tristimulus, PerfectDiffuserHasYOneAndScalesLinearly) {
  auto cmfs = LoadObserver();
  ASSERT_TRUE(cmfs.ok()) << cmfs.error().ToString();
  for (const char* name : {"A", "D65", "FL11", "LED-B3", "E"}) {
    auto e = LoadIlluminant(name);
    ASSERT_TRUE(e.ok()) << name;
    const Xyz w = WhitePoint(*e, *cmfs);
    EXPECT_NEAR(w.y(), 1.0, 1e-14) << name;
    const Xyz half = ReflectanceToXyz(Spectrum::Constant(0.5), *e, *cmfs);
    EXPECT_NEAR((half - 0.5 * w).norm(), 0.0, 1e-14) << name;
  }
}

// Equal-energy E has chromaticity (1/3, 1/3) by construction of the CMFs over 360-830 nm;
// on 400-700 nm the truncated tails move it by < 0.001 (measured with colour-science on the
// same grid: x 0.33332, y 0.33383).
TEST(Tristimulus, EqualEnergyWhiteIsNearOneThird) {
  auto cmfs = LoadObserver();
  ASSERT_TRUE(cmfs.ok());
  const Eigen::Vector3d xyy = XyzToXyy(WhitePoint(Spectrum::Constant(1.0), *cmfs));
  EXPECT_NEAR(xyy[0], 1.0 / 3.0, 1e-3);
  EXPECT_NEAR(xyy[1], 1.0 / 3.0, 1e-3);
}

// Closed forms: (a*, b*) = (3, 4) has C* = 5 and h = atan2(4, 3) = 53.1301°; (-1, -1) is in
// the third quadrant at 225°.  Round trip to 1e-12.
TEST(Lch, MatchesClosedFormsAndRoundTrips) {
  const Eigen::Vector3d lch = LabToLch(Lab(50, 3, 4));
  EXPECT_NEAR(lch[1], 5.0, 1e-12);
  EXPECT_NEAR(lch[2], std::atan2(4.0, 3.0) * 180.0 / std::numbers::pi, 1e-12);
  EXPECT_NEAR(LabToLch(Lab(50, -1, -1))[2], 225.0, 1e-12);
  EXPECT_EQ(LabToLch(Lab(50, 0, 0))[2], 0.0);
  EXPECT_NEAR((LchToLab(LabToLch(Lab(30, -20, 7))) - Lab(30, -20, 7)).norm(), 0.0, 1e-12);
}

TEST(DeltaE1976, IsEuclidean) {
  EXPECT_NEAR(DeltaE1976(Lab(50, 0, 0), Lab(53, 4, 0)), 5.0, 1e-12);
}

// CIE 15:2004 Table T.3: D65 (2°) has u' = 0.1978, v' = 0.4683 (4 decimals: tolerance 1e-4).
TEST(UvPrime, D65WhiteMatchesTheCieTable) {
  const Eigen::Vector2d uv = XyzToUvPrime(WhiteD65());
  EXPECT_NEAR(uv[0], 0.1978, 1e-4);
  EXPECT_NEAR(uv[1], 0.4683, 1e-4);
  EXPECT_TRUE(XyzToUvPrime(Xyz::Zero()).allFinite());
}

// McCamy (1992) on the CIE chromaticities of A (0.44758, 0.40745; 2856 K) and D65 (0.31272,
// 0.32903; 6504 K): McCamy's stated accuracy near the locus is about 2 K at these points.
TEST(CctFromXyMcCamy, RecoversTheCctOfAAndD65) {
  auto a = CctFromXyMcCamy(0.44758, 0.40745);
  auto d65 = CctFromXyMcCamy(0.31272, 0.32903);
  ASSERT_TRUE(a.ok() && d65.ok());
  EXPECT_NEAR(*a, 2856.0, 2.0);
  EXPECT_NEAR(*d65, 6504.0, 2.0);
  EXPECT_FALSE(CctFromXyMcCamy(0.3, 0.1858).ok());
}

// The 34 pairs of Sharma, Wu & Dalal (2005) Table 1 (calibration/data/golden/
// ciede2000_sharma2005.csv, typed from the paper).  The paper prints ΔE00 to 4 decimals, so a
// correct implementation is within half a unit of the last digit: tolerance 5e-5 (+1e-9 for
// the decimal representation).  Pairs 7-8 and 13-14 test hue-angle conventions (achromatic
// hue 0, the 180° tie); 17-24 the RT term and the hue mean across 0°/360°.
TEST(DeltaE2000, MatchesAll34SharmaWuDalalPairs) {
  const auto golden = testing::ReadGolden("golden/ciede2000_sharma2005.csv");
  ASSERT_EQ(golden.rows.size(), 34u);
  for (const std::string& pair : golden.row_names) {
    const auto& r = golden.rows.at(pair);
    const Lab a(r[0], r[1], r[2]), b(r[3], r[4], r[5]);
    EXPECT_NEAR(DeltaE2000(a, b), r[6], 5e-5 + 1e-9) << "pair " << pair;
  }
}

// ΔE00 is symmetric in its arguments (the formula uses means and absolute hue differences;
// the tie rule keeps pair 14 symmetric too) and zero for identical colours.  Tolerance 1e-12.
TEST(DeltaE2000, IsSymmetricAndZeroOnTheDiagonal) {
  const auto golden = testing::ReadGolden("golden/ciede2000_sharma2005.csv");
  for (const std::string& pair : golden.row_names) {
    const auto& r = golden.rows.at(pair);
    const Lab a(r[0], r[1], r[2]), b(r[3], r[4], r[5]);
    EXPECT_NEAR(DeltaE2000(a, b), DeltaE2000(b, a), 1e-12) << "pair " << pair;
    EXPECT_EQ(DeltaE2000(a, a), 0.0);
  }
}

// Between greys only the lightness term is left: ΔE00 = |ΔL*| / S_L with
// S_L = 1 + 0.015 (L̄ - 50)² / √(20 + (L̄ - 50)²) (eq. 18), closed form; tolerance 1e-12.
TEST(DeltaE2000, GreysDifferOnlyByTheLightnessTerm) {
  EXPECT_NEAR(DeltaE2000(Lab(49, 0, 0), Lab(51, 0, 0)), 2.0, 1e-12);  // L̄ = 50: S_L = 1
  const double s_l = 1.0 + 0.015 * 2.25 / std::sqrt(22.25);         // L̄ = 51.5
  EXPECT_NEAR(DeltaE2000(Lab(50, 0, 0), Lab(53, 0, 0)), 3.0 / s_l, 1e-12);
}

}  // namespace
}  // namespace impasto::spectral
