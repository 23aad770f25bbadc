#include <cmath>

#include <gtest/gtest.h>

#include "spectral/colour.h"
#include "spectral/test_util.h"

namespace impasto::spectral {
namespace {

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
