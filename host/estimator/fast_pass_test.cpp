// The vectorised paths (fast_pass.h: the clean-pixel fast path and the vectorised selection of
// fast_select.cpp) against the scalar path they short-cut: both run on the same rendered stack
// — shadows (normals tilted up to ~60°), varnish highlights, clipped samples, a dark frame —
// and must agree pixel by pixel.  Only the clone (AVX-512, AVX2 or SSE2) that this CPU selects
// is exercised.
//
// Tolerance: none.  The fast path performs the same float operations in the same order as
// SolvePixel/SolveReflectance, with FMA contraction off in its AVX-512/AVX2 clones
// (CMakeLists.txt), so the decisions (kept count, flags) are identical and every value is
// bit-identical; the planes are compared exactly (kPlaneTolerance = 0).  A wrong decision
// moves a normal by degrees; even a reordered sum shows up here as a named 1-ulp difference.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "estimator/estimator.h"
#include "estimator/estimator_test_util.h"
#include "estimator/fast_pass.h"

namespace impasto::estimator {
namespace {

using testing_util::RenderStack;
using testing_util::RunPass;
using testing_util::SynthOptions;

constexpr float kPlaneTolerance = 0.0f;  // bit-identical: see the file comment

// Bumps tilting up to ~60° (lights behind the surface: attached shadows), three paints (one
// bright enough for the top lamp plus the lobe to clip, one dark near the noise floor), the
// varnish lobe for highlights, read noise, black level 256 and a dark frame.
imaging::Stack HardStack(bool near) {
  SynthOptions o;
  o.width = 96;
  o.height = 80;
  o.exposure_codes = 62000.0;
  o.black_level = 256.0;
  o.read_noise_codes = 25.0;
  o.beta = 3.0;
  o.gamma_rad = 0.08;
  o.near = near;
  o.lamp_distance_mm = 400.0;
  // Near lamps: a fine pitch gives geometry tiles of ~19 px (≤ 0.02° direction error), wide
  // enough for the fast path (it leaves tiles under 16 px to the scalar path).
  o.pixel_pitch_mm = 0.01;
  o.normal = [](int x, int y) {
    const double u = 1.3 * std::sin(x * 0.21) * std::cos(y * 0.17);
    const double v = 1.3 * std::cos(x * 0.13) * std::sin(y * 0.19);
    return Eigen::Vector3d(u, v, 1.0);
  };
  o.albedo_at = [](int x, int y) {
    switch ((x / 24 + y / 20) % 3) {
      case 0: return Eigen::Vector3d(0.95, 0.93, 0.9);
      case 1: return Eigen::Vector3d(0.5, 0.35, 0.2);
      default: return Eigen::Vector3d(0.03, 0.025, 0.04);
    }
  };
  imaging::Stack s = RenderStack(o);
  s.dark = imaging::ImageU16(o.width, o.height, 3, 256);
  // A little fixed pattern in the dark frame, so the per-pixel dark subtraction matters.
  for (int y = 0; y < o.height; ++y)
    for (int x = 0; x < o.width; ++x)
      for (int c = 0; c < 3; ++c) s.dark->at(x, y, c) = static_cast<uint16_t>(254 + (x * 7 + y * 3 + c) % 5);
  return s;
}

void ExpectPlanesAgree(const imaging::ImageF& a, const imaging::ImageF& b, const char* name) {
  ASSERT_EQ(a.samples().size(), b.samples().size()) << name;
  int differ = 0;
  for (size_t i = 0; i < a.samples().size(); ++i) {
    if (!(std::abs(a.samples()[i] - b.samples()[i]) <= kPlaneTolerance)) {
      if (++differ <= 3) ADD_FAILURE() << name << " sample " << i << ": " << a.samples()[i] << " vs " << b.samples()[i];
    }
  }
  EXPECT_EQ(differ, 0) << name;
}

template <typename T>
void ExpectPlanesEqual(const imaging::Image<T>& a, const imaging::Image<T>& b, const char* name) {
  ASSERT_EQ(a.samples().size(), b.samples().size()) << name;
  int differ = 0;
  for (size_t i = 0; i < a.samples().size(); ++i) {
    if (a.samples()[i] != b.samples()[i] && ++differ <= 3) {
      ADD_FAILURE() << name << " sample " << i << ": " << +a.samples()[i] << " vs " << +b.samples()[i];
    }
  }
  EXPECT_EQ(differ, 0) << name;
}

void ExpectArchivesAgree(const archive::Archive& a, const archive::Archive& b) {
  ExpectPlanesAgree(a.normal_x, b.normal_x, "normal_x");
  ExpectPlanesAgree(a.normal_y, b.normal_y, "normal_y");
  for (int k = 0; k < 3; ++k) ExpectPlanesAgree(a.coefficients[k], b.coefficients[k], "sigma");
  ExpectPlanesAgree(a.confidence, b.confidence, "confidence");
}

void ExpectQualityEqual(const Quality& a, const Quality& b) {
  ExpectPlanesEqual(a.kept_count, b.kept_count, "kept_count");
  ExpectPlanesEqual(a.flags, b.flags, "flags");
  ExpectPlanesAgree(a.sqrt_cond, b.sqrt_cond, "sqrt_cond");
}

void CheckPassAgreement(const imaging::Stack& stack, EstimatorOptions fast_opt, bool expect_selection) {
  EstimatorOptions scalar_opt = fast_opt;
  scalar_opt.scalar_pass = true;
  auto fast = RunPass(stack, fast_opt);
  auto scalar = RunPass(stack, scalar_opt);
  ASSERT_TRUE(fast.ok() && scalar.ok());
  // The stack must exercise both paths and every kind of rejection, or the test proves little.
  const auto& c = scalar->counts;
  EXPECT_EQ(c.fast_path, 0);
  EXPECT_EQ(c.fast_selection, 0);
  // Some pixels drop lights in the vectorised selection (fast_select.cpp): distant lamps, and
  // near lamps on tiles of ≥ 16 px (the per-tile lazily filled table).
  if (expect_selection) {
    EXPECT_GT(fast->counts.fast_selection, 0);
  } else {
    EXPECT_EQ(fast->counts.fast_selection, 0);
  }
  ::testing::Test::RecordProperty("selection_share", std::to_string(static_cast<double>(fast->counts.fast_selection) /
                                                                    static_cast<double>(c.pixels)));
  EXPECT_GT(c.saturated, 0);
  EXPECT_GT(c.shadowed, 0);
  EXPECT_GT(c.highlight, 0);
  const double fast_share = static_cast<double>(fast->counts.fast_path) / static_cast<double>(c.pixels);
  ::testing::Test::RecordProperty("fast_share", std::to_string(fast_share));
  EXPECT_GT(fast_share, 0.1);
  EXPECT_LT(fast_share, 0.9);
  EXPECT_EQ(fast->counts.pixels, c.pixels);
  EXPECT_EQ(fast->counts.invalid, c.invalid);
  EXPECT_EQ(fast->counts.saturated, c.saturated);
  EXPECT_EQ(fast->counts.shadowed, c.shadowed);
  EXPECT_EQ(fast->counts.highlight, c.highlight);
  EXPECT_EQ(fast->counts.kept_sum, c.kept_sum);
  ExpectArchivesAgree(fast->archive, scalar->archive);
  ExpectQualityEqual(fast->quality, scalar->quality);
  ExpectPlanesAgree(fast->rho, scalar->rho, "rho_prime");
}

TEST(FastPass, AgreesWithScalarPathOnShadowsHighlightsAndClipping) {
  CheckPassAgreement(HardStack(false), EstimatorOptions{}, true);
}

TEST(FastPass, AgreesWithScalarPathWithNearLightsAndLuminance) {
  // Near lamps: per-tile directions, lazily cached solves and the per-tile selection table
  // (filled on first use of a subset); luminance instead of G.
  EstimatorOptions o;
  o.use_luminance = true;
  CheckPassAgreement(HardStack(true), o, true);
}

TEST(FastPass, NearLightTileBoundSetsTheTileAndKeepsTheScalarBits) {
  // The tile bound (EstimatorOptions::tile_direction_error_deg) sizes the geometry tiles
  // T = ⌊2·tol·z_min / pitch⌋ (flatfield.cpp); each tiling is checked against the scalar path
  // with the same tiling.  A bound of 0.005° gives tiles under 16 px, which stay scalar: the
  // fast path must then finish no pixel and the planes must still agree.
  const auto stack = HardStack(true);
  double z_min = 1e300;
  for (const auto& f : stack.frames) z_min = std::min(z_min, f.lamp.position_mm->z());
  for (const double bound_deg : {0.005, 0.05}) {
    EstimatorOptions o;
    o.tile_direction_error_deg = bound_deg;
    auto setup = FlatFieldSetup::Create(stack, o);
    ASSERT_TRUE(setup.ok()) << setup.error().ToString();
    const double tol_rad = bound_deg * M_PI / 180.0;
    const int expect_px = std::clamp(static_cast<int>(2.0 * tol_rad * z_min / stack.pixel_pitch_mm), 1, 32);
    EXPECT_EQ(setup->tile_px, expect_px) << bound_deg;
    // The reported error is the half-tile offset over z_min: within the bound by construction.
    EXPECT_LE(setup->tile_direction_error_deg, bound_deg) << bound_deg;
    if (setup->tile_px < 16) {
      EstimatorOptions scalar_opt = o;
      scalar_opt.scalar_pass = true;
      auto fast = RunPass(stack, o);
      auto scalar = RunPass(stack, scalar_opt);
      ASSERT_TRUE(fast.ok() && scalar.ok());
      EXPECT_EQ(fast->counts.fast_path + fast->counts.fast_selection, 0) << "tiles of " << setup->tile_px << " px";
      ExpectArchivesAgree(fast->archive, scalar->archive);
      ExpectQualityEqual(fast->quality, scalar->quality);
    } else {
      CheckPassAgreement(stack, o, true);
    }
  }
  // Out of (0, 1]°: a clear error naming the field.
  EstimatorOptions bad;
  bad.tile_direction_error_deg = 0.0;
  auto r = Estimate(stack, bad);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().where.find("tile_direction_error_deg"), std::string::npos) << r.error().ToString();
}

TEST(FastPass, EstimateAgreesIncludingReflectanceBoundsAndSpecularCandidates) {
  // The whole estimator: the real reflectance step (σ = Mρ′, envelope, bounded solve) and the
  // highlight candidates of eq. (16) collected from fast-path pixels too, so the fitted lobe
  // must come out the same.
  const auto stack = HardStack(false);
  EstimatorOptions fast_opt;
  fast_opt.specular_max_pixels = 1024;  // a decimated candidate grid (stride 3 at 96 × 80)
  EstimatorOptions scalar_opt = fast_opt;
  scalar_opt.scalar_pass = true;
  auto fast = Estimate(stack, fast_opt);
  auto scalar = Estimate(stack, scalar_opt);
  ASSERT_TRUE(fast.ok()) << fast.error().ToString();
  ASSERT_TRUE(scalar.ok()) << scalar.error().ToString();
  ExpectArchivesAgree(fast->archive, scalar->archive);
  ExpectQualityEqual(fast->quality, scalar->quality);
  EXPECT_EQ(fast->archive.specular.present, scalar->archive.specular.present);
  // Identical candidates give an identical LM fit; 1e-9 relative is double round-off.
  EXPECT_NEAR(fast->archive.specular.gamma_rad, scalar->archive.specular.gamma_rad,
              1e-9 * std::abs(scalar->archive.specular.gamma_rad));
  EXPECT_NEAR(fast->archive.specular.beta, scalar->archive.specular.beta, 1e-9 * std::abs(scalar->archive.specular.beta));
  const auto jf = nlohmann::json::parse(fast->report_json);
  const auto js = nlohmann::json::parse(scalar->report_json);
  EXPECT_GT(jf["counts"]["fast_path"].get<int64_t>(), 0);
  EXPECT_EQ(js["counts"]["fast_path"].get<int64_t>(), 0);
  EXPECT_GT(jf["counts"]["fast_selection"].get<int64_t>(), 0);
  EXPECT_EQ(jf["counts"]["bounded_reflectance"], js["counts"]["bounded_reflectance"]);
}

}  // namespace
}  // namespace impasto::estimator
