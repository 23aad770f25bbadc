// Tests of the accuracy metrics (`impasto evaluate`): ΔE00 of a reflectance pair under FL11,
// D65 and A against colour-science's independent pipeline, identical spectra giving 0, and
// CompareSpectra averaging the per-pixel figure over the pixels it evaluates.
#include "estimator/evaluate.h"

#include <array>

#include <gtest/gtest.h>

#include "spectral/library.h"

namespace impasto::estimator {
namespace {

constexpr int kN = spectral::kNumSamples;

// The pair, closed forms on the canonical grid (400-700 nm, 5 nm): a ramp from 0.2 to 0.7
// (a warm, yellowish surface) and a flat 0.45 grey.
spectral::Spectrum Ramp() {
  spectral::Spectrum s;
  for (int i = 0; i < kN; ++i) s[i] = 0.2 + 0.5 * (5.0 * i) / 300.0;
  return s;
}
spectral::Spectrum Grey() { return spectral::Spectrum::Constant(0.45); }

// Reference values computed once with colour-science 0.4.7 (the bench venv), on the same
// 400-700/5 nm grid:
//   shape = SpectralShape(400, 700, 5); cmfs = MSDS_CMFS["CIE 1931 2 Degree Standard
//   Observer"].align(shape); E = SDS_ILLUMINANTS[name].align(shape);
//   XYZ = sd_to_XYZ(sd, cmfs, E, method="Integration") / 100 for both spectra and for the
//   perfect diffuser (the white); Lab = XYZ_to_Lab(XYZ, XYZ_to_xy(white));
//   delta_E(Lab_ramp, Lab_grey, method="CIE 2000").
// FL11's white there is XYZ (1.00941, 1, 0.64345): the spectral white, not FL11's nominal
// chromaticity, as in our WhitePoint().
struct Reference {
  const char* illuminant;
  double de00;
};
constexpr std::array<Reference, 3> kColourScience{{
    {"FL11", 16.254964},
    {"D65", 15.048285},
    {"A", 16.988086},
}};
// Tolerance 1e-4: both sides sum the same 61 samples in double precision; the reference is
// printed to 6 decimals, and an error in the white point, the Lab transfer or any CIEDE2000
// term moves ΔE00 by far more than that.
constexpr double kTolDe00 = 1e-4;

TEST(ReflectanceDeltaE00, MatchesColourScienceUnderFl11D65AndA) {
  auto cmfs = spectral::LoadObserver();
  ASSERT_TRUE(cmfs.ok()) << cmfs.error().message;
  for (const Reference& ref : kColourScience) {
    auto e = spectral::LoadIlluminant(ref.illuminant);
    ASSERT_TRUE(e.ok()) << e.error().message;
    EXPECT_NEAR(ReflectanceDeltaE00(Ramp(), Grey(), *e, *cmfs), ref.de00, kTolDe00) << ref.illuminant;
    // ΔE00 is symmetric in its arguments (Sharma et al. 2005: only differences and means of
    // the two colours enter), so the swapped pair meets the same reference and tolerance.
    EXPECT_NEAR(ReflectanceDeltaE00(Grey(), Ramp(), *e, *cmfs), ref.de00, kTolDe00) << ref.illuminant;
  }
}

TEST(ReflectanceDeltaE00, IdenticalSpectraAreZeroUnderFl11) {
  auto cmfs = spectral::LoadObserver();
  auto fl11 = spectral::LoadIlluminant("FL11");
  ASSERT_TRUE(cmfs.ok() && fl11.ok());
  // Same spectrum, same Lab: exactly 0 up to round-off (1e-12).
  EXPECT_NEAR(ReflectanceDeltaE00(Ramp(), Ramp(), *fl11, *cmfs), 0.0, 1e-12);
}

// An archive whose basis makes pixel (0, 0) the ramp exactly (σ = (1, 0, 0), S_0 = ramp) and
// pixel (1, 0) the grey exactly (σ = (0, 1, 0), S_1 = grey); pixel (2, 0) is invalid (Q = 0).
archive::Archive TwoPixelArchive() {
  archive::Archive a;
  a.normal_x = imaging::ImageF(3, 1, 1, 0.0f);
  a.normal_y = imaging::ImageF(3, 1, 1, 0.0f);
  for (auto& c : a.coefficients) c = imaging::ImageF(3, 1, 1, 0.0f);
  a.confidence = imaging::ImageF(3, 1, 1, 1.0f);
  a.basis = {Ramp(), Grey(), spectral::Spectrum::Constant(0.0)};
  a.coefficients[0].at(0, 0) = 1.0f;
  a.coefficients[1].at(1, 0) = 1.0f;
  a.coefficients[0].at(2, 0) = 5.0f;  // would be a large error if it were counted
  a.confidence.at(2, 0) = 0.0f;
  return a;
}

TEST(CompareSpectra, AveragesTheColourScienceDeltaE00UnderEveryIlluminant) {
  const archive::Archive a = TwoPixelArchive();
  const spectral::Spectrum ramp = Ramp(), grey = Grey();
  // Truth swapped: pixel (0, 0) is really grey, (1, 0) really the ramp, so each valid pixel
  // is off by the reference pair's ΔE00 and the mean is that figure again.
  const auto truth = [&](int x, int) -> const spectral::Spectrum* { return x == 0 ? &grey : &ramp; };
  auto a_spd = spectral::LoadIlluminant("A");
  ASSERT_TRUE(a_spd.ok());
  auto e = CompareSpectra(a, truth, *a_spd);
  ASSERT_TRUE(e.ok()) << e.error().message;
  EXPECT_EQ(e->evaluated, 2);  // the Q = 0 pixel is skipped
  EXPECT_NEAR(e->mean_de00_fl11, kColourScience[0].de00, kTolDe00);
  EXPECT_NEAR(e->mean_de00_d65, kColourScience[1].de00, kTolDe00);
  EXPECT_NEAR(e->mean_de00_a, kColourScience[2].de00, kTolDe00);
  // The capture lamp here is A: the same figure under its own name.
  EXPECT_NEAR(e->mean_de00_capture, kColourScience[2].de00, kTolDe00);
}

TEST(CompareSpectra, ExactEstimateHasZeroErrorUnderFl11) {
  const archive::Archive a = TwoPixelArchive();
  const spectral::Spectrum ramp = Ramp(), grey = Grey();
  const auto truth = [&](int x, int) -> const spectral::Spectrum* { return x == 0 ? &ramp : &grey; };
  auto d65 = spectral::LoadIlluminant("D65");
  ASSERT_TRUE(d65.ok());
  auto e = CompareSpectra(a, truth, *d65);
  ASSERT_TRUE(e.ok()) << e.error().message;
  // Estimate = truth at both pixels: every ΔE00 and the RMSE are round-off (1e-9).
  EXPECT_NEAR(e->mean_de00_fl11, 0.0, 1e-9);
  EXPECT_NEAR(e->mean_de00_a, 0.0, 1e-9);
  EXPECT_NEAR(e->mean_rmse, 0.0, 1e-9);
}

TEST(CompareSpectra, IlluminantWithoutVisibleEnergyIsAnError) {
  const archive::Archive a = TwoPixelArchive();
  const spectral::Spectrum grey = Grey();
  const auto truth = [&](int, int) -> const spectral::Spectrum* { return &grey; };
  auto e = CompareSpectra(a, truth, spectral::Spectrum::Constant(0.0));
  ASSERT_FALSE(e.ok());
  EXPECT_NE(e.error().message.find("capture illuminant"), std::string::npos) << e.error().message;
}

}  // namespace
}  // namespace impasto::estimator
