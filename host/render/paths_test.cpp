// The fast path (per-lamp 3×3 operators, linearity of eq. 10 in σ and E) against the
// brute-force 61-sample spectral path on random scenes, including a line-spectrum
// fluorescent lamp (CIE FL11) and a narrow LED (Gaussian, 10 nm FWHM): the issue asks for
// agreement within 1e-5 relative.
#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "render/render.h"
#include "render/test_scenes.h"
#include "spectral/library.h"

namespace impasto::render {
namespace {

spectral::Spectrum NarrowLed(double peak_nm, double fwhm_nm) {
  spectral::Spectrum s;
  const double sigma = fwhm_nm / (2.0 * std::sqrt(2.0 * std::log(2.0)));
  for (int i = 0; i < spectral::kNumSamples; ++i) {
    const double d = spectral::kCanonicalGrid.WavelengthNm(i) - peak_nm;
    s[i] = std::exp(-0.5 * d * d / (sigma * sigma));
  }
  return s;
}

// Largest per-pixel disagreement, relative to the pixel's largest channel; pixels darker
// than 1e-6 of the image's brightest are compared against that floor instead (float output
// carries ~6e-8 relative rounding, so a zero pixel cannot have a meaningful relative error).
double MaxRelativeDifference(const imaging::ImageF& a, const imaging::ImageF& b) {
  double peak = 0.0;
  for (float v : b.samples()) peak = std::max(peak, std::abs(static_cast<double>(v)));
  double worst = 0.0;
  for (size_t p = 0; p < b.pixel_count(); ++p) {
    double scale = 1e-6 * peak, diff = 0.0;
    for (int c = 0; c < 3; ++c) {
      scale = std::max(scale, std::abs(static_cast<double>(b.data()[3 * p + c])));
      diff = std::max(diff, std::abs(static_cast<double>(a.data()[3 * p + c]) - b.data()[3 * p + c]));
    }
    worst = std::max(worst, diff / scale);
  }
  return worst;
}

TEST(PathsTest, FastAndSpectralAgreeOnRandomScenesWithLineAndNarrowSpectra) {
  auto cmfs = spectral::LoadObserver();
  ASSERT_TRUE(cmfs.ok()) << cmfs.error().ToString();
  auto camera = spectral::LoadCamera(spectral::kDefaultCamera);
  ASSERT_TRUE(camera.ok()) << camera.error().ToString();
  std::vector<std::pair<std::string, spectral::Spectrum>> spds;
  for (const char* name : {"D65", "A", "FL11", "LED-B3"}) {
    auto s = spectral::LoadIlluminant(name);
    ASSERT_TRUE(s.ok()) << s.error().ToString();
    spds.emplace_back(name, *s);
  }
  spds.emplace_back("LED 530 nm / 10 nm", NarrowLed(530.0, 10.0));
  spds.emplace_back("LED 450 nm / 10 nm", NarrowLed(450.0, 10.0));

  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  const ResponseSet responses[] = {CieXyzResponse(*cmfs), CameraResponse(*camera)};
  for (int scene = 0; scene < 12; ++scene) {
    const archive::Archive a = testing::RandomArchive(40, 30, rng, 0.8);
    auto canvas = Canvas::FromArchive(a);
    ASSERT_TRUE(canvas.ok());
    Material m = MaterialFromArchive(a);
    // γ ≥ 0.05: the fast path's arccos (A&S 4.4.46, ≤ 2e-8 rad) then moves the lobe by
    // < 1e-6 relative (d ln D / dφ = 2 ln2 φ / γ²), well inside the 1e-5 budget.
    m.lobe = {true, 0.05 + 0.3 * u01(rng), 1.0 + 150.0 * u01(rng), 1.45, "test"};
    Lighting lighting;
    const int n_lights = 1 + scene % 3;
    for (int j = 0; j < n_lights; ++j) {
      Light l;
      const auto& [name, spd] = spds[(scene + 2 * j) % spds.size()];
      l.spd = spd;
      l.spd_name = name;
      l.intensity = 0.2 + u01(rng);
      const double az = 2 * M_PI * u01(rng), el = 0.3 + 1.2 * u01(rng);
      l.direction = Eigen::Vector3d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az),
                                    std::sin(el));
      if (j % 2 == 1) {
        l.kind = LightKind::kPoint;
        l.position_mm = l.direction * (30.0 + 100.0 * u01(rng));
      }
      lighting.lights.push_back(l);
    }
    if (scene % 2 == 0) {
      lighting.ambient = {spds[scene % spds.size()].second, "ambient", 0.05 + 0.2 * u01(rng)};
    }
    View view;
    if (scene % 3 != 0) {
      view = View{false, 360 * u01(rng), 35 + 55 * u01(rng), 0.0, 30 + 30 * u01(rng)};
    }
    auto cam = Camera::Create(view, canvas->width_mm(), canvas->height_mm(), 48, 36);
    ASSERT_TRUE(cam.ok());
    for (const ResponseSet& r : responses) {
      RenderOptions fast, spectral_path;
      fast.supersample = spectral_path.supersample = 1 + scene % 2;
      spectral_path.path = RenderPath::kSpectral;
      auto f = Render(*canvas, m, lighting, *cam, r, fast);
      auto s = Render(*canvas, m, lighting, *cam, r, spectral_path);
      ASSERT_TRUE(f.ok() && s.ok());
      double peak = 0.0;
      for (float v : s->samples()) peak = std::max(peak, static_cast<double>(v));
      EXPECT_GT(peak, 0.01) << "scene " << scene << " is black: the test would prove nothing";
      EXPECT_LT(MaxRelativeDifference(*f, *s), 1e-5) << "scene " << scene << " " << r.name;
    }
  }
}

}  // namespace
}  // namespace impasto::render
