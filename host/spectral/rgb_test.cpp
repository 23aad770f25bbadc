#include <cmath>

#include <gtest/gtest.h>

#include "spectral/colour.h"
#include "spectral/test_util.h"

namespace impasto::spectral {
namespace {

Eigen::Matrix3d GoldenMatrix(const testing::GoldenTable& g, const std::string& row) {
  Eigen::Matrix3d m;
  const auto& v = g.rows.at(row);
  for (int i = 0; i < 9; ++i) m(i / 3, i % 3) = v.at(static_cast<size_t>(i));
  return m;
}

// XYZ -> RGB matrices derived from the primaries and the D65 white, against colour-science's
// derived matrices (golden/matrices.csv).  Tolerance 1e-12: the same 3x3 algebra.
TEST(RgbSpaces, MatricesMatchColourScience) {
  const auto g = testing::ReadGolden("golden/matrices.csv");
  EXPECT_NEAR((XyzToRgbMatrix(RgbSpace::kSrgb) - GoldenMatrix(g, "xyz_to_rgb:srgb")).norm(),
              0.0, 1e-12);
  EXPECT_NEAR(
      (XyzToRgbMatrix(RgbSpace::kDisplayP3) - GoldenMatrix(g, "xyz_to_rgb:display_p3")).norm(),
      0.0, 1e-12);
  EXPECT_NEAR((XyzToRgbMatrix(RgbSpace::kLinearRec709) - XyzToRgbMatrix(RgbSpace::kSrgb)).norm(),
              0.0, 0.0);
}

// IEC 61966-2-1 prints the XYZ -> sRGB matrix to 4 decimals (3.2406 -1.5372 -0.4986 / ...),
// computed from a 4-digit D65 XYZ, so the exactly derived matrix differs from it by up to
// 3.7e-4 (measured).  Tolerance 5e-4: wrong primaries or white would be off by > 1e-2.
TEST(RgbSpaces, SrgbMatrixRoundsToTheIecPublishedOne) {
  Eigen::Matrix3d iec;
  iec << 3.2406, -1.5372, -0.4986, -0.9689, 1.8758, 0.0415, 0.0557, -0.2040, 1.0570;
  EXPECT_LT((XyzToRgbMatrix(RgbSpace::kSrgb) - iec).cwiseAbs().maxCoeff(), 5e-4);
}

// The D65 white (x, y = 0.3127, 0.3290, Y = 1) maps to RGB (1, 1, 1) in every space, and
// RgbToXyz is the inverse.  Tolerance 1e-12.
TEST(RgbSpaces, WhiteMapsToOnesAndMatricesAreInverse) {
  const Xyz white = XyyToXyz(Eigen::Vector3d(0.3127, 0.3290, 1.0));
  for (RgbSpace s : {RgbSpace::kSrgb, RgbSpace::kDisplayP3, RgbSpace::kLinearRec709}) {
    EXPECT_NEAR((XyzToLinearRgb(white, s) - Rgb::Ones()).norm(), 0.0, 1e-12);
    EXPECT_NEAR((RgbToXyzMatrix(s) * XyzToRgbMatrix(s) - Eigen::Matrix3d::Identity()).norm(),
                0.0, 1e-12);
  }
}

// IEC 61966-2-1 eqs: encode(0.0031308) = 12.92·0.0031308 = 0.040449936 (the knee),
// encode(0.5) = 1.055·0.5^(1/2.4) − 0.055 = 0.735356983..., encode(1) = 1.  Tolerance 1e-9.
TEST(SrgbTransfer, MatchesTheIecFormulaAndMirrorsNegatives) {
  EXPECT_NEAR(SrgbEncode(0.0031308), 0.040449936, 1e-9);
  EXPECT_NEAR(SrgbEncode(0.5), 1.055 * std::pow(0.5, 1 / 2.4) - 0.055, 1e-15);
  EXPECT_NEAR(SrgbEncode(0.5), 0.735356983, 1e-9);
  EXPECT_NEAR(SrgbEncode(1.0), 1.0, 1e-15);
  EXPECT_EQ(SrgbEncode(-0.5), -SrgbEncode(0.5));
  EXPECT_EQ(SrgbDecode(-0.2), -SrgbDecode(0.2));
  EXPECT_GT(SrgbEncode(1.5), 1.0);  // not clamped
}

// decode(encode(v)) = v over [-2, 2] in steps of 1e-3 and around the knee.  The IEC knees
// (0.0031308 linear, 0.04045 encoded) are not exactly consistent: between them the two
// branches differ by < 1e-8, the tolerance near the knee; elsewhere 1e-12 relative.
TEST(SrgbTransfer, EncodeDecodeRoundTrip) {
  for (int i = -2000; i <= 2000; ++i) {
    const double v = i * 1e-3;
    EXPECT_NEAR(SrgbDecode(SrgbEncode(v)), v, 1e-12 * std::abs(v) + 1e-15) << v;
    EXPECT_NEAR(SrgbEncode(SrgbDecode(v)), v, 1e-12 * std::abs(v) + 1e-15) << v;
  }
  for (double v = 0.0031; v < 0.0032; v += 1e-6) {
    EXPECT_NEAR(SrgbDecode(SrgbEncode(v)), v, 1e-8) << v;
  }
}

// Bradford and CAT16 (von Kries, D = 1) against colour-science's
// matrix_chromatic_adaptation_VonKries (golden/matrices.csv).  Tolerance 1e-12.
TEST(Adaptation, MatricesMatchColourScience) {
  const auto g = testing::ReadGolden("golden/matrices.csv");
  // Whites from the x, y colour-science uses (CIE 15:2004 Table T.3 to 5 decimals / 4 for D65).
  const Xyz a = XyyToXyz(Eigen::Vector3d(0.44758, 0.40745, 1.0));
  const Xyz d50 = XyyToXyz(Eigen::Vector3d(0.34570, 0.35850, 1.0));
  const Xyz d65 = XyyToXyz(Eigen::Vector3d(0.3127, 0.3290, 1.0));
  const std::pair<const char*, Cat> cats[] = {{"Bradford", Cat::kBradford},
                                              {"CAT16", Cat::kCat16}};
  for (const auto& [name, cat] : cats) {
    const std::string n(name);
    EXPECT_NEAR((AdaptationMatrix(a, d65, cat) - GoldenMatrix(g, n + ":A->D65")).norm(), 0.0,
                1e-12) << n;
    EXPECT_NEAR((AdaptationMatrix(d50, d65, cat) - GoldenMatrix(g, n + ":D50->D65")).norm(),
                0.0, 1e-12) << n;
    EXPECT_NEAR((AdaptationMatrix(d65, d50, cat) - GoldenMatrix(g, n + ":D65->D50")).norm(),
                0.0, 1e-12) << n;
  }
}

// Von Kries properties: the source white goes to the destination white, the same white gives
// the identity, and A->B then B->A is the identity.  Tolerance 1e-12.
TEST(Adaptation, MapsWhiteToWhiteAndInvertsItself) {
  for (Cat cat : {Cat::kBradford, Cat::kCat16}) {
    const Eigen::Matrix3d m = AdaptationMatrix(WhiteD50(), WhiteD65(), cat);
    EXPECT_NEAR((m * WhiteD50() - WhiteD65()).norm(), 0.0, 1e-12);
    EXPECT_NEAR((AdaptationMatrix(WhiteD65(), WhiteD65(), cat) - Eigen::Matrix3d::Identity())
                    .norm(),
                0.0, 1e-12);
    EXPECT_NEAR((AdaptationMatrix(WhiteD65(), WhiteD50(), cat) * m -
                 Eigen::Matrix3d::Identity()).norm(),
                0.0, 1e-12);
  }
}

}  // namespace
}  // namespace impasto::spectral
