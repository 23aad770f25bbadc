#include <cmath>

#include <gtest/gtest.h>

#include "spectral/colour.h"
#include "spectral/test_util.h"

namespace impasto::spectral {
namespace {

Spectrum Row(const testing::GoldenTable& g, const std::string& name) {
  Spectrum s;
  for (int i = 0; i < kNumSamples; ++i) s[i] = g.rows.at(name).at(static_cast<size_t>(i));
  return s;
}

// Planck's law against colour.sd_blackbody with the same c2 (golden/cct_illuminants.csv).
// Tolerance 1e-12 relative: the same formula, rearranged here to avoid overflow.
TEST(Planck, MatchesColourScienceBlackbody) {
  const auto g = testing::ReadGolden("golden/cct_illuminants.csv");
  for (double t : {2856.0, 5000.0, 6500.0}) {
    const Spectrum want = Row(g, "planck_" + std::to_string(static_cast<int>(t)) + "K");
    const Spectrum got = Planck(t);
    for (int i = 0; i < kNumSamples; ++i) EXPECT_NEAR(got[i], want[i], 1e-12 * want[i]) << t;
  }
}

// Wien's displacement law, λ_max·T = b = 2.897771955e-3 m·K (CODATA 2018): at 6000 K the
// peak is at 482.96 nm, so the largest grid sample is 480 or 485 nm.  Planck is 1 at 560 nm
// and stays finite at extreme temperatures (no overflow at 500 K, no loss at 1e6 K).
TEST(Planck, PeaksWhereWienSaysAndStaysFinite) {
  const Spectrum s = Planck(6000.0);
  int peak = 0;
  for (int i = 0; i < kNumSamples; ++i) peak = s[i] > s[peak] ? i : peak;
  EXPECT_NEAR(kCanonicalGrid.WavelengthNm(peak), 2.897771955e-3 / 6000.0 * 1e9, 2.5);
  EXPECT_EQ(s[32], 1.0);
  EXPECT_TRUE(Planck(500.0).AllFinite());
  EXPECT_GT(Planck(500.0)[0], 0.0);
  EXPECT_TRUE(Planck(1e6).AllFinite());
  // Rayleigh-Jeans limit: at very high T the ratio tends to (560/λ)^4; tolerance 1e-3.
  EXPECT_NEAR(Planck(1e8)[0], std::pow(560.0 / 400.0, 4), 1e-3);
}

// D65 and D50 regenerated from their CCTs against the CIE tables.  The tables' CCTs are the
// nominal 6500 K and 5000 K times 1.4388/1.4380 (the c2 revision, CIE 15:2004 §3.1 note), i.e.
// 6503.6 K and 5002.8 K, not the rounded 6504/5003 K: with 6504 K the 3-decimal rounding of
// M1 flips (-0.294 instead of -0.295) and the result is off by 0.046 at 410 nm (measured).
// With the exact CCT the worst difference is 8.5e-4 (measured, D65 at 545 nm), the tables'
// 3-decimal print; tolerance 1e-3 on a scale of 100 at 560 nm.
TEST(DaylightFromCct, RegeneratesTheD65AndD50Tables) {
  constexpr double kC2Revision = 1.4388 / 1.4380;
  for (const auto& [name, nominal_k] : {std::pair<const char*, double>{"D65", 6500.0},
                                        {"D50", 5000.0}}) {
    auto table = LoadIlluminant(name);
    auto made = DaylightFromCct(nominal_k * kC2Revision);
    ASSERT_TRUE(table.ok() && made.ok()) << name;
    double worst = 0;
    for (int i = 0; i < kNumSamples; ++i) {
      worst = std::max(worst, std::abs((*made)[i] - (*table)[i]));
    }
    EXPECT_LT(worst, 1e-3) << name;
  }
}

// Against colour.sd_CIE_illuminant_D_series(CCT_to_xy_CIE_D(T), M1_M2_rounding=True) over the
// locus, both branches of x_D (eq. 3.3 switches at 7000 K).  Tolerance 1e-9: same formulas.
TEST(DaylightFromCct, MatchesColourScienceAcrossTheLocus) {
  const auto g = testing::ReadGolden("golden/cct_illuminants.csv");
  for (int t : {4000, 5003, 6504, 10000, 25000}) {
    const Spectrum want = Row(g, "daylight_" + std::to_string(t) + "K");
    auto got = DaylightFromCct(t);
    ASSERT_TRUE(got.ok()) << got.error().ToString();
    for (int i = 0; i < kNumSamples; ++i) EXPECT_NEAR((*got)[i], want[i], 1e-9) << t;
    EXPECT_NEAR((*got)[32], 100.0, 1e-9);
  }
}

TEST(DaylightFromCct, OutsideTheLocusIsAnError) {
  auto low = DaylightFromCct(3000.0);
  ASSERT_FALSE(low.ok());
  EXPECT_EQ(low.error().code, ErrorCode::kOutOfRange);
  EXPECT_FALSE(DaylightFromCct(26000.0).ok());
  EXPECT_FALSE(DaylightFromCct(std::nan("")).ok());
}

}  // namespace
}  // namespace impasto::spectral
