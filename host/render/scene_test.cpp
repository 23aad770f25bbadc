// Geometry and shading against closed forms: rays meet the two-triangle quad where they
// should, bilinear sampling is exact on linear data and never bleeds invalid texels, and a
// white diffuser renders to the illuminant's white point with the cosine and 1/r² laws.
#include <cmath>

#include <gtest/gtest.h>

#include "render/render.h"
#include "render/test_scenes.h"
#include "spectral/colour.h"
#include "spectral/library.h"

namespace impasto::render {
namespace {

archive::Archive Flat(int w, int h, double w_mm, double h_mm) {
  archive::Archive a = testing::MakeArchive(w, h, w_mm, h_mm, [](int, int) { return testing::Texel{}; });
  for (auto& b : a.basis) b = spectral::Spectrum();
  for (int i = 0; i < spectral::kNumSamples; ++i) a.basis[0][i] = 1.0;  // S(λ) = σ_0
  return a;
}

TEST(SceneTest, OrthographicPixelCentresHitTexelCentres) {
  auto canvas = Canvas::FromArchive(Flat(16, 8, 160, 80));
  ASSERT_TRUE(canvas.ok());
  auto cam = Camera::Create(View{}, 160, 80, 16, 8);
  ASSERT_TRUE(cam.ok());
  for (int y = 0; y < 8; ++y) {
    for (int x = 0; x < 16; ++x) {
      Hit hit;
      ASSERT_TRUE(canvas->Intersect(cam->Generate(x + 0.5, y + 0.5), &hit));
      EXPECT_NEAR(hit.u, (x + 0.5) / 16, 1e-12);  // exact up to rounding
      EXPECT_NEAR(hit.v, (y + 0.5) / 8, 1e-12);
      EXPECT_NEAR(hit.point_mm.x(), -75.0 + 10.0 * x, 1e-9);
      EXPECT_NEAR(hit.point_mm.y(), 35.0 - 10.0 * y, 1e-9);
    }
  }
}

TEST(SceneTest, PerspectiveCentreRayHitsCanvasCentreAndEdgesMiss) {
  auto canvas = Canvas::FromArchive(Flat(4, 4, 100, 50));
  ASSERT_TRUE(canvas.ok());
  for (double az : {0.0, 77.0, 200.0}) {
    for (double el : {20.0, 60.0, 90.0}) {
      auto cam = Camera::Create(View{false, az, el, 0.0, 40.0}, 100, 50, 64, 48);
      ASSERT_TRUE(cam.ok());
      Hit hit;
      ASSERT_TRUE(canvas->Intersect(cam->Generate(32, 24), &hit));
      EXPECT_NEAR(hit.u, 0.5, 1e-9);
      EXPECT_NEAR(hit.v, 0.5, 1e-9);
    }
  }
  Hit hit;
  EXPECT_FALSE(canvas->Intersect(Ray{{60, 0, 10}, {0, 0, -1}}, &hit));   // beside the quad
  EXPECT_FALSE(canvas->Intersect(Ray{{0, 0, 10}, {0, 0, 1}}, &hit));     // pointing away
  EXPECT_FALSE(canvas->Intersect(Ray{{0, 0, 10}, {1, 0, 0}}, &hit));     // parallel
  EXPECT_TRUE(canvas->Intersect(Ray{{-49.9, 24.9, 10}, {0, 0, -1}}, &hit));  // corner, tri 1
  EXPECT_TRUE(canvas->Intersect(Ray{{49.9, -24.9, 10}, {0, 0, -1}}, &hit));  // corner, tri 2
}

TEST(SceneTest, BilinearIsExactOnLinearDataAndSkipsInvalidTexels) {
  archive::Archive a = testing::MakeArchive(4, 3, 4, 3, [](int x, int y) {
    testing::Texel t;
    t.sigma = {0.1 * x + 0.2 * y, 1.0, 0.0};
    if (x == 3) {
      t.sigma = {100.0, 100.0, 100.0};
      t.confidence = 0.0;
    }
    return t;
  });
  auto canvas = Canvas::FromArchive(a);
  ASSERT_TRUE(canvas.ok());
  SurfaceSample s;
  // Between texel centres (1,1) and (2,2): σ0 = 0.1·1.5 + 0.2·1.5 (linear data, exact).
  ASSERT_TRUE(canvas->Sample(2.0 / 4, 2.0 / 3, &s));
  EXPECT_NEAR(s.sigma[0], 0.45, 1e-6);  // float planes
  // Halfway to the invalid column 3: only column 2 contributes.
  ASSERT_TRUE(canvas->Sample(3.0 / 4, 1.5 / 3, &s));
  EXPECT_NEAR(s.sigma[0], 0.2 + 0.2, 1e-6);
  EXPECT_NEAR(s.sigma[1], 1.0, 1e-6);
  EXPECT_FALSE(canvas->Sample(1.0, 0.5, &s));  // the invalid column itself
}

class ShadingTest : public ::testing::Test {
 protected:
  void SetUp() override {
    auto cmfs = spectral::LoadObserver();
    ASSERT_TRUE(cmfs.ok());
    cmfs_ = *cmfs;
    auto d65 = spectral::LoadIlluminant("D65");
    ASSERT_TRUE(d65.ok());
    d65_ = *d65;
  }
  Eigen::Vector3d RenderCentre(const archive::Archive& a, const Light& l, int px = 4,
                               int py = 4) {
    auto canvas = Canvas::FromArchive(a);
    auto cam = Camera::Create(View{}, canvas->width_mm(), canvas->height_mm(), a.width(),
                              a.height());
    Lighting lighting;
    lighting.lights.push_back(l);
    Material m = MaterialFromArchive(a);
    auto img = Render(*canvas, m, lighting, *cam, CieXyzResponse(cmfs_), {});
    EXPECT_TRUE(img.ok());
    return {img->at(px, py, 0), img->at(px, py, 1), img->at(px, py, 2)};
  }
  spectral::Cmfs cmfs_;
  spectral::Spectrum d65_;
};

TEST_F(ShadingTest, WhiteDiffuserHeadOnIsTheIlluminantWhitePoint) {
  Light l;
  l.spd = d65_;
  const Eigen::Vector3d xyz = RenderCentre(Flat(9, 9, 90, 90), l);
  const Eigen::Vector3d want = spectral::WhitePoint(d65_, cmfs_);
  EXPECT_NEAR(xyz[1], 1.0, 1e-6);  // normalisation k = 1/Σ E ȳ Δλ; float output
  EXPECT_NEAR(xyz[0], want[0], 1e-6);
  EXPECT_NEAR(xyz[2], want[2], 1e-6);
  // D65 chromaticity from CIE 15:2004 Table T.3 (x 0.31272, y 0.32903).  The paper's
  // 400-700 nm range drops the CMFs' tails (measured here: y 0.32933), so 5e-4.
  EXPECT_NEAR(xyz[0] / xyz.sum(), 0.31272, 5e-4);
  EXPECT_NEAR(xyz[1] / xyz.sum(), 0.32903, 5e-4);
}

TEST_F(ShadingTest, CosineAndInverseSquareLaws) {
  Light l;
  l.spd = d65_;
  l.direction = Eigen::Vector3d(std::sin(M_PI / 3), 0, std::cos(M_PI / 3));
  EXPECT_NEAR(RenderCentre(Flat(9, 9, 90, 90), l)[1], 0.5, 1e-6);  // cos 60° incidence
  l.kind = LightKind::kPoint;
  l.position_mm = Eigen::Vector3d(0, 0, 100);
  // Pixel (0,4) of a 90 mm canvas sampled at 9 px sits at x = −40 mm: Y = d²/r² · cos θ =
  // (d/r)³ with r = √(100² + 40²).
  const double r = std::hypot(100.0, 40.0);
  EXPECT_NEAR(RenderCentre(Flat(9, 9, 90, 90), l, 0, 4)[1], std::pow(100.0 / r, 3), 1e-6);
  EXPECT_NEAR(RenderCentre(Flat(9, 9, 90, 90), l, 4, 4)[1], 1.0, 1e-6);
}

TEST_F(ShadingTest, MirrorHighlightIsBetaTimesNormalFresnel) {
  archive::Archive a = Flat(9, 9, 90, 90);
  a.specular = {true, 0.07, 164.0, 1.45, "paper"};
  Light l;
  l.spd = d65_;
  // l = v = n: φ = 0 so D = 1, θ_q = 0 so F = ((n−1)/(n+1))², G = 1, cos θ_v = 1 (eq. 10).
  const double f0 = std::pow(0.45 / 2.45, 2);
  EXPECT_NEAR(RenderCentre(a, l)[1], 1.0 + 164.0 * f0, 1e-5);
  a.specular.present = false;  // "no specular lobe" in the archive: diffuse only
  EXPECT_NEAR(RenderCentre(a, l)[1], 1.0, 1e-6);
}

}  // namespace
}  // namespace impasto::render
