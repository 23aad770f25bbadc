#include <cmath>

#include <gtest/gtest.h>

#include "spectral/colour.h"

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
// on 400-700 nm the truncated tails move it by < 0.001 (measured 0.0003 in x and y).
TEST(Tristimulus, EqualEnergyWhiteIsNearOneThird) {
  auto cmfs = LoadObserver();
  ASSERT_TRUE(cmfs.ok());
  const Eigen::Vector3d xyy = XyzToXyy(WhitePoint(Spectrum::Constant(1.0), *cmfs));
  EXPECT_NEAR(xyy[0], 1.0 / 3.0, 1e-3);
  EXPECT_NEAR(xyy[1], 1.0 / 3.0, 1e-3);
}

}  // namespace
}  // namespace impasto::spectral
