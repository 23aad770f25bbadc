// The fused fast path (fast_render.h): the orthographic vector kernel against the general
// per-pixel path on random scenes, the colour matrix folded into the lamp operators against
// the matrix applied afterwards, integer frames against render_io's Quantise, and the sRGB
// table against the IEC 61966-2-1 formula written out here.
#include <bit>
#include <cmath>
#include <cstdint>
#include <random>
#include <tuple>

#include <gtest/gtest.h>

#include "render/colour_out.h"
#include "render/fast_encode.h"
#include "render/fast_render.h"
#include "render/render_io.h"
#include "render/test_scenes.h"
#include "spectral/colour.h"
#include "spectral/library.h"

namespace impasto::render {
namespace {

// IEC 61966-2-1:1999 §5.2, the encoding written from the standard's constants.
double IecSrgbEncode(double v) {
  return v <= 0.0031308 ? 12.92 * v : 1.055 * std::pow(v, 1.0 / 2.4) - 0.055;
}

struct Scene {
  archive::Archive archive;
  Canvas canvas;
  Material material;
  Lighting lighting;
};

// A painting with tilted normals, 10 % invalid texels (confidence 0) and a varnish lobe,
// under 1–3 distant lamps and, for odd seeds, ambient light.
Scene RandomScene(int seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  Scene s;
  s.archive = testing::MakeArchive(97, 61, 48.5, 30.5, [&](int, int) {
    testing::Texel t;
    const double th = 0.7 * u01(rng), ph = 2 * M_PI * u01(rng);
    t.nx = std::sin(th) * std::cos(ph);
    t.ny = std::sin(th) * std::sin(ph);
    t.sigma = {0.2 + 1.4 * u01(rng), 0.3 * (u01(rng) - 0.5), 0.3 * (u01(rng) - 0.5)};
    t.confidence = u01(rng) < 0.1 ? 0.0 : 1.0;
    return t;
  });
  s.canvas = *Canvas::FromArchive(s.archive);
  s.material = MaterialFromArchive(s.archive);
  s.material.lobe = {true, 0.05 + 0.3 * u01(rng), 1.0 + 150.0 * u01(rng), 1.45, "test"};
  const char* spds[] = {"D65", "A", "FL11"};
  for (int j = 0; j < 1 + seed % 3; ++j) {
    Light l;
    l.spd = *spectral::LoadIlluminant(spds[(seed + j) % 3]);
    l.intensity = 0.2 + 0.6 * u01(rng);
    const double az = 2 * M_PI * u01(rng), el = 0.3 + 1.2 * u01(rng);
    l.direction =
        Eigen::Vector3d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
    s.lighting.lights.push_back(l);
  }
  if (seed % 2 == 1) s.lighting.ambient = {*spectral::LoadIlluminant("D65"), "D65", 0.1};
  return s;
}

// What a reference frame covers: its brightest second channel, and how many pixels are
// black in the first two channels (rays that missed the canvas or invalid texels).
struct Coverage {
  double peak = 0.0;
  int zeros = 0;
};
Coverage CoverageOf(const imaging::ImageF& b) {
  Coverage c;
  for (size_t p = 0; p < b.pixel_count(); ++p) {
    c.peak = std::max(c.peak, double(b.data()[3 * p + 1]));
    c.zeros += b.data()[3 * p] == 0.0f && b.data()[3 * p + 1] == 0.0f;
  }
  return c;
}

// Largest |a − b| over a pixel's channels relative to that pixel's largest |b| channel, with
// a floor of 1e-6 of the frame's peak (as paths_test.cpp).
double MaxRelativeDifference(const imaging::ImageF& a, const imaging::ImageF& b) {
  double peak = 0.0;
  for (float v : b.samples()) peak = std::max(peak, std::abs(double(v)));
  double worst = 0.0;
  for (size_t p = 0; p < b.pixel_count(); ++p) {
    double scale = 1e-6 * peak, diff = 0.0;
    for (int c = 0; c < 3; ++c) {
      scale = std::max(scale, std::abs(double(b.data()[3 * p + c])));
      diff = std::max(diff, std::abs(double(a.data()[3 * p + c]) - b.data()[3 * p + c]));
    }
    worst = std::max(worst, diff / scale);
  }
  return worst;
}

// 1100 × 380: three 512-pixel tiles and a remainder per row, the canvas (aspect 1.59) not
// filling the 2.89 frame, so whole columns miss it.
Camera WideCamera(const Canvas& canvas) {
  return *Camera::Create(View{}, canvas.width_mm(), canvas.height_mm(), 1100, 380);
}

TEST(FastKernelTest, OrthoKernelMatchesThePerPixelPathInResponseAndSrgbSpace) {
  const ResponseSet xyz = CieXyzResponse(*spectral::LoadObserver());
  const Eigen::Matrix3d to_srgb = spectral::XyzToRgbMatrix(spectral::RgbSpace::kSrgb);
  for (int seed = 0; seed < 6; ++seed) {
    const Scene s = RandomScene(seed);
    const Camera cam = WideCamera(s.canvas);
    for (const Eigen::Matrix3d& m : {Eigen::Matrix3d(Eigen::Matrix3d::Identity()), to_srgb}) {
      FrameOutput kernel, per_pixel;
      kernel.matrix = per_pixel.matrix = m;
      per_pixel.kernel = RowKernel::kPerPixel;
      imaging::ImageF a, b;
      ASSERT_TRUE(RenderFrameInto(s.canvas, s.material, s.lighting, cam, xyz, {}, kernel, &a).ok());
      ASSERT_TRUE(
          RenderFrameInto(s.canvas, s.material, s.lighting, cam, xyz, {}, per_pixel, &b).ok());
      const auto [peak, zeros] = CoverageOf(b);
      EXPECT_GT(peak, 0.05) << "seed " << seed << ": a black frame would prove nothing";
      EXPECT_GT(zeros, 1100 * 380 / 3) << "seed " << seed << ": the misses must be tested too";
      // The two differ by the arccos (A&S 4.4.46 in both: φ² = (1−x)p² versus (√(1−x)p)²),
      // e^x (polynomial, < 1e-14, versus std::exp) and (P M) σ versus P (M σ): all ~1e-15
      // relative in double, then one float rounding each (6e-8): 1e-6 is 16 float ulps.
      EXPECT_LT(MaxRelativeDifference(a, b), 1e-6) << "seed " << seed;
    }
  }
}

TEST(FastKernelTest, PinholeKernelMatchesThePerPixelPath) {
  const ResponseSet camera_rgb = CameraResponse(*spectral::LoadCamera(spectral::kDefaultCamera));
  const ResponseSet xyz = CieXyzResponse(*spectral::LoadObserver());
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  for (int seed = 0; seed < 6; ++seed) {
    const Scene s = RandomScene(20 + seed);
    // Grazing to steep viewpoints; a wide field of view so the canvas leaves parts of the
    // frame empty (rays that miss) and its edges cross pixel rows at an angle.
    const View view{false, 360 * u01(rng), 30 + 60 * u01(rng), 0.0, 40 + 40 * u01(rng)};
    const Camera cam = *Camera::Create(view, s.canvas.width_mm(), s.canvas.height_mm(), 700, 300);
    FrameOutput kernel, per_pixel;
    per_pixel.kernel = RowKernel::kPerPixel;
    const ResponseSet& r = seed % 2 ? camera_rgb : xyz;
    imaging::ImageF a, b;
    ASSERT_TRUE(RenderFrameInto(s.canvas, s.material, s.lighting, cam, r, {}, kernel, &a).ok());
    ASSERT_TRUE(RenderFrameInto(s.canvas, s.material, s.lighting, cam, r, {}, per_pixel, &b).ok());
    const auto [peak, zeros] = CoverageOf(b);
    EXPECT_GT(peak, 0.05) << "seed " << seed << ": a black frame would prove nothing";
    EXPECT_GT(zeros, 700 * 300 / 20) << "seed " << seed << ": the misses must be tested too";
    // Per pixel the kernel computes v, q, θ_q and F(θ_q) as the general path does, with the
    // same arccos polynomial; it differs by e^x (< 3e-10), the order of a few sums (~1e-16)
    // and the hit point written out rather than by barycentrics (~1e-16): 1e-6 is 16 float
    // ulps of the brightest channel.
    EXPECT_LT(MaxRelativeDifference(a, b), 1e-6) << "seed " << seed;
  }
}

TEST(FastKernelTest, IntegerFramesMatchQuantiseOfTheFloatFrame) {
  const ResponseSet xyz = CieXyzResponse(*spectral::LoadObserver());
  ColourOptions colour;
  colour.exposure_ev = 1.0;  // push the highlights past 1 so the clamp is exercised
  for (int seed = 0; seed < 3; ++seed) {
    const Scene s = RandomScene(10 + seed);
    const Camera cam = WideCamera(s.canvas);
    const Eigen::Vector3d white = SceneWhite(s.lighting, xyz);
    const Eigen::Matrix3d m = *OutputMatrix(colour, white);
    FrameOutput reference;
    reference.matrix = m;
    reference.kernel = RowKernel::kPerPixel;
    imaging::ImageF linear;
    ASSERT_TRUE(
        RenderFrameInto(s.canvas, s.material, s.lighting, cam, xyz, {}, reference, &linear).ok());
    for (const bool srgb : {true, false}) {
      const OutputSpace space = srgb ? OutputSpace::kSrgb : OutputSpace::kLinearRec709;
      FrameOutput fused;
      fused.matrix = m;
      fused.srgb_transfer = srgb;
      imaging::ImageU8 u8;
      imaging::ImageU16 u16;
      const auto& [c, m8, l] = std::tie(s.canvas, s.material, s.lighting);
      ASSERT_TRUE(RenderFrameInto(c, m8, l, cam, xyz, {}, fused, &u8).ok());
      ASSERT_TRUE(RenderFrameInto(c, m8, l, cam, xyz, {}, fused, &u16).ok());
      const std::vector<uint16_t> q8 = Quantise(linear, space, 8);
      const std::vector<uint16_t> q16 = Quantise(linear, space, 16);
      int worst8 = 0, worst16 = 0, off16 = 0, saturated = 0;
      for (size_t i = 0; i < q8.size(); ++i) {
        worst8 = std::max(worst8, std::abs(int(u8.data()[i]) - int(q8[i])));
        const int d16 = std::abs(int(u16.data()[i]) - int(q16[i]));
        worst16 = std::max(worst16, d16);
        off16 += d16 != 0;
        saturated += q16[i] == 65535;
      }
      EXPECT_GT(saturated, 0) << "seed " << seed << ": the clamp at 1 is not exercised";
      // Float values within 1 float ulp (the kernel test above) and a table within 1e-6 of the
      // formula (test below) move a code only where the exact value lies within ~0.07 code
      // of a rounding boundary: at most one code, and rarely.
      EXPECT_LE(worst8, 1) << "seed " << seed << (srgb ? " sRGB" : " linear");
      EXPECT_LE(worst16, 1) << "seed " << seed << (srgb ? " sRGB" : " linear");
      // Over every float in [0, 1] the table moves 0.026 % of 16-bit codes (measured); 1 %
      // leaves room for the float frames' own last-ulp differences, and a wrong transfer
      // or rounding would move most codes.
      EXPECT_LT(off16, int(q16.size() / 100)) << "seed " << seed;
    }
  }
}

TEST(FastKernelTest, SrgbTableIsWithinOneMillionthOfTheIecFormula) {
  const fast::SrgbTable& table = fast::GetSrgbTable();
  double worst = 0.0;
  float worst_at = 0.0f;
  // Every 37th float from 2^-12 (below the knee) to 1: 2.7 million values, every cell.
  for (uint32_t bits = std::bit_cast<uint32_t>(0x1p-12f); bits <= 0x3f800000u; bits += 37) {
    const float v = std::bit_cast<float>(bits);
    const double e = std::abs(double(fast::EncodeSrgb(table, v)) - IecSrgbEncode(v));
    if (e > worst) {
      worst = e;
      worst_at = v;
    }
  }
  // Bound derived in fast_encode.h: ≤ 4.9e-7 interpolation + ≤ 2e-7 float rounding.
  EXPECT_LT(worst, 1e-6) << "at v = " << worst_at;
  EXPECT_GT(worst, 1e-8) << "suspiciously exact: is the table being tested?";
  EXPECT_EQ(fast::EncodeSrgb(table, 0.0f), 0.0f);
  EXPECT_NEAR(fast::EncodeSrgb(table, 1.0f), 1.0f, 1e-7);  // the table's last entry, exact f(1)
  EXPECT_EQ(fast::EncodeSrgb(table, -0.5f), 0.0f);          // clamped
  EXPECT_NEAR(fast::EncodeSrgb(table, 2.0f), 1.0f, 1e-7);
}

TEST(FastKernelTest, NonFiniteValuesAreReportedNotClampedAway) {
  Scene s = RandomScene(3);
  for (Light& l : s.lighting.lights) l.intensity = HUGE_VAL;  // Inf: every lit sum is Inf
  const ResponseSet xyz = CieXyzResponse(*spectral::LoadObserver());
  FrameOutput out;
  out.srgb_transfer = true;
  imaging::ImageU8 u8;
  const Status st = RenderFrameInto(s.canvas, s.material, s.lighting, WideCamera(s.canvas), xyz,
                                    {}, out, &u8);
  ASSERT_FALSE(st.ok());
  EXPECT_EQ(st.error().code, ErrorCode::kNumerical) << st.error().ToString();
}

}  // namespace
}  // namespace impasto::render
