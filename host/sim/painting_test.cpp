// The virtual painting's relief and composition: impasto walls past 60°, flat areas, weave
// texture, normals that agree with the height field, a picture rather than noise.
#include "sim/painting.h"

#include <cmath>
#include <cstdio>
#include <numbers>
#include <set>

#include <gtest/gtest.h>

namespace impasto::sim {
namespace {

constexpr double kRadToDeg = 180.0 / std::numbers::pi;

TEST(Painting, SlopeHistogramReachesPastSixtyDegreesAndKeepsFlatAreas) {
  const Painting p = GeneratePainting(PaintingConfig{}, 256, 256, 0.2, 3);
  size_t steep = 0, flat = 0;
  double max_slope_deg = 0.0;
  for (int y = 0; y < 256; ++y) {
    for (int x = 0; x < 256; ++x) {
      const double slope_deg = std::acos(std::clamp<double>(p.normals.at(x, y, 2), -1, 1)) * kRadToDeg;
      max_slope_deg = std::max(max_slope_deg, slope_deg);
      steep += slope_deg > 60.0;
      flat += slope_deg < 10.0;
    }
  }
  const double n = 256.0 * 256.0;
  std::printf("slopes: %.2f %% > 60 deg, %.1f %% < 10 deg, max %.1f deg, %d strokes\n",
              100.0 * steep / n, 100.0 * flat / n, max_slope_deg, p.stroke_count);
  // Issue item 1: ridges and edges past 60° — require a real population (≥ 0.3 % of
  // pixels), not one stray pixel; and flat areas (the sky) cover at least 20 %.
  EXPECT_GT(steep / n, 0.003) << "max slope " << max_slope_deg;
  EXPECT_GT(max_slope_deg, 65.0);
  EXPECT_GT(flat / n, 0.20);
  EXPECT_GT(p.stroke_count, 20);
}

TEST(Painting, NormalsAreUnitAndMatchCentralDifferencesOfTheHeight) {
  const double pitch = 0.2;
  const Painting p = GeneratePainting(PaintingConfig{}, 96, 80, pitch, 7);
  for (int y = 1; y < 79; y += 7) {
    for (int x = 1; x < 95; x += 5) {
      const double nx = p.normals.at(x, y, 0), ny = p.normals.at(x, y, 1), nz = p.normals.at(x, y, 2);
      EXPECT_NEAR(nx * nx + ny * ny + nz * nz, 1.0, 1e-6);  // float storage
      // n ∝ (−∂h/∂x, −∂h/∂y, 1), y up = rows down: ∂h/∂y = (h[y−1] − h[y+1]) / 2p.
      const double dhdx = (p.height_mm.at(x + 1, y) - p.height_mm.at(x - 1, y)) / (2 * pitch);
      const double dhdy = (p.height_mm.at(x, y - 1) - p.height_mm.at(x, y + 1)) / (2 * pitch);
      EXPECT_NEAR(nx / nz, -dhdx, 1e-4 * (1 + std::fabs(dhdx)));
      EXPECT_NEAR(ny / nz, -dhdy, 1e-4 * (1 + std::fabs(dhdy)));
    }
  }
}

TEST(Painting, TiltedPlaneGivesItsExactNormal) {
  // h = 0.3 x − 0.2 y (mm): n = (−0.3, 0.2, 1)/|…| everywhere, borders included.
  imaging::ImageF h(20, 10, 1);
  const double pitch = 0.5;
  for (int y = 0; y < 10; ++y) {
    for (int x = 0; x < 20; ++x) {
      const double xm = x * pitch, ym = -y * pitch;  // y up
      h.at(x, y) = static_cast<float>(0.3 * xm - 0.2 * ym);
    }
  }
  const imaging::ImageF n = NormalsFromHeight(h, pitch);
  const double norm = std::sqrt(0.09 + 0.04 + 1.0);
  for (auto [x, y] : {std::pair{0, 0}, {19, 9}, {7, 4}}) {
    EXPECT_NEAR(n.at(x, y, 0), -0.3 / norm, 1e-5);
    EXPECT_NEAR(n.at(x, y, 1), 0.2 / norm, 1e-5);
    EXPECT_NEAR(n.at(x, y, 2), 1.0 / norm, 1e-5);
  }
}

TEST(Painting, IsAPictureOfRegionsWithWeaveInTheFlatSky) {
  const Painting p = GeneratePainting(PaintingConfig{}, 250, 200, 1.0, 1);
  std::set<int> present(p.region.samples().begin(), p.region.samples().end());
  // All ten regions of the composition appear at a 250 × 200 mm canvas.
  EXPECT_EQ(present.size(), DefaultRegions().size());
  // Top-left is sky (flat: no strokes), bottom middle is field or path.
  EXPECT_EQ(p.region.at(5, 5), 0);
  EXPECT_FALSE(DefaultRegions()[0].has_strokes);
  // Sky relief is weave only: within ground + weave amplitude, and not constant.
  float lo = 1e9f, hi = -1e9f;
  for (int y = 0; y < 10; ++y) {
    for (int x = 0; x < 10; ++x) {
      lo = std::min(lo, p.height_mm.at(x, y));
      hi = std::max(hi, p.height_mm.at(x, y));
    }
  }
  const PaintingConfig c;
  EXPECT_GE(lo, c.ground_mm - 1e-6);
  EXPECT_LE(hi, c.ground_mm + c.weave_amplitude_mm + 1e-6);
  EXPECT_GT(hi - lo, 0.2 * c.weave_amplitude_mm);
}

TEST(Painting, SameSeedSameReliefDifferentSeedDifferentStrokes) {
  const Painting a = GeneratePainting(PaintingConfig{}, 64, 64, 0.2, 5);
  const Painting b = GeneratePainting(PaintingConfig{}, 64, 64, 0.2, 5);
  const Painting c = GeneratePainting(PaintingConfig{}, 64, 64, 0.2, 6);
  EXPECT_TRUE(std::equal(a.height_mm.samples().begin(), a.height_mm.samples().end(),
                         b.height_mm.samples().begin()));
  EXPECT_FALSE(std::equal(a.height_mm.samples().begin(), a.height_mm.samples().end(),
                          c.height_mm.samples().begin()));
}

}  // namespace
}  // namespace impasto::sim
