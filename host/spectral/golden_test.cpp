// Outside references computed by colour-science 0.4.7 and written by
// calibration/tools/export_tables.py (golden/*.csv; each file's header holds the exact calls).
// Regenerate with:  python3 calibration/tools/export_tables.py
#include <gtest/gtest.h>

#include "spectral/colour.h"
#include "spectral/table.h"
#include "spectral/test_util.h"

#include "common/paths.h"

namespace impasto::spectral {
namespace {

// ColorChecker (N Ohta) under D65 and A, CIE 1931 2° (and 10°), the canonical grid.  Both sides form the
// same 61-term sums from the same table values, so they agree to summation-order rounding;
// tolerances: XYZ 1e-10, L*a*b* 1e-8 (L* ~ 116·Y^(1/3) amplifies by < 100), RGB 1e-9.  A grid
// shifted by one sample or a trapezoid instead of the CIE sum moves XYZ by ~1e-3.
void CheckColorChecker(const char* illuminant_name, const char* golden_file,
                       Observer observer = Observer::kCie1931_2deg) {
  const auto golden = testing::ReadGolden(golden_file);
  ASSERT_EQ(golden.rows.size(), 24u);
  auto cmfs = LoadObserver(observer);
  auto illuminant = LoadIlluminant(illuminant_name);
  auto checker = LoadReflectanceSet("colorchecker");
  ASSERT_TRUE(cmfs.ok() && illuminant.ok() && checker.ok());
  const Xyz white = WhitePoint(*illuminant, *cmfs);
  // The sRGB white of IEC 61966-2-1 (x, y = 0.3127, 0.3290), the destination of adaptation.
  const Xyz srgb_white = XyyToXyz(Eigen::Vector3d(0.3127, 0.3290, 1.0));
  const bool adapt = std::string(illuminant_name) != "D65";
  const Eigen::Matrix3d cat = AdaptationMatrix(white, srgb_white, Cat::kBradford);
  for (const std::string& name : golden.row_names) {
    auto patch = checker->Find(name);
    ASSERT_TRUE(patch.ok()) << name;
    const Xyz xyz = ReflectanceToXyz(**patch, *illuminant, *cmfs);
    const Lab lab = XyzToLab(xyz, white);
    const Rgb lin = XyzToLinearRgb(adapt ? Xyz(cat * xyz) : xyz, RgbSpace::kSrgb);
    const char* xyz_cols[] = {"X", "Y", "Z"};
    const char* lab_cols[] = {"L", "a", "b"};
    const char* lin_cols[] = {"R_lin", "G_lin", "B_lin"};
    const char* enc_cols[] = {"R_srgb", "G_srgb", "B_srgb"};
    for (int c = 0; c < 3; ++c) {
      EXPECT_NEAR(xyz[c], golden.At(name, xyz_cols[c]), 1e-10) << name << " " << xyz_cols[c];
      EXPECT_NEAR(lab[c], golden.At(name, lab_cols[c]), 1e-8) << name << " " << lab_cols[c];
      EXPECT_NEAR(lin[c], golden.At(name, lin_cols[c]), 1e-9) << name << " " << lin_cols[c];
      EXPECT_NEAR(SrgbEncode(lin[c]), golden.At(name, enc_cols[c]), 1e-9)
          << name << " " << enc_cols[c];
    }
  }
}

TEST(GoldenColorChecker, XyzLabAndSrgbUnderD65MatchColourScience) {
  CheckColorChecker("D65", "golden/colorchecker_D65_2deg.csv");
}

TEST(GoldenColorChecker, XyzLabAndSrgbUnderAMatchColourScience) {
  CheckColorChecker("A", "golden/colorchecker_A_2deg.csv");
}

// The same with the CIE 1964 10° observer (the RGB columns are only a computation check:
// sRGB is defined for the 2° observer).
TEST(GoldenColorChecker, TenDegreeObserverUnderD65MatchesColourScience) {
  CheckColorChecker("D65", "golden/colorchecker_D65_10deg.csv", Observer::kCie1964_10deg);
}

// Sprague interpolation of 10 nm tables (380-730 interior, 400-720 with the CIE 167 boundary
// extension at 400-410 nm) through LoadSpectralTable, against colour.SpragueInterpolator.
// Tolerance 1e-12: the same quintic evaluated in a different order.
void CheckSprague(const char* tag) {
  const auto dir = CalibrationDataDir() / "golden";
  auto source = LoadSpectralTable(dir / (std::string("sprague_source_") + tag + ".csv"));
  auto expected = LoadSpectralTable(dir / (std::string("sprague_expected_") + tag + ".csv"));
  ASSERT_TRUE(source.ok()) << source.error().ToString();
  ASSERT_TRUE(expected.ok()) << expected.error().ToString();
  ASSERT_EQ(source->size(), expected->size());
  for (size_t s = 0; s < source->size(); ++s) {
    for (int i = 0; i < kNumSamples; ++i) {
      EXPECT_NEAR(source->at(s)[i], expected->at(s)[i], 1e-12)
          << tag << " " << source->names()[s] << " at " << kCanonicalGrid.WavelengthNm(i);
    }
  }
}

TEST(GoldenSprague, TenNanometreInteriorGridMatchesColourScience) { CheckSprague("380_730_10"); }
TEST(GoldenSprague, TenNanometreGridWithBoundaryMatchesColourScience) {
  CheckSprague("400_720_10");
}

}  // namespace
}  // namespace impasto::spectral
