// Two implementations of the same physics (issue item 7, first bullet): the simulator's
// noise-free frames against this renderer, which renders the simulator's truth (normals,
// basis coefficients, varnish lobe) under the simulator's own lamps in the camera's RGB.
//
// Units: the simulator writes DN = black + (k / gain) · W_i · ρ_i with W_i the white's camera
// response over its largest channel (sim::WhiteRgb), k the exposure in electrons, and ρ_i the
// camera value per unit of white (METHOD.md eqs 1, 10).  The renderer's camera output is per
// channel in white-board units (response.h, kPerChannel), i.e. ρ_i / W_i · max W — so the
// expected frame is black + (k / gain) · W_i · render_i.  Lamps at infinity: the simulator
// displaces the surface by its paint height (≤ 1 mm), which moves a finite lamp's 1/r² and
// direction by ~1e-3 while the renderer's canvas is the flat quad of §6.
#include <cmath>

#include <gtest/gtest.h>

#include "common/paths.h"
#include "render/render.h"

#ifdef IMPASTO_HAVE_SIM
#include "sim/simulate.h"
#endif

namespace impasto::render {
namespace {

#ifdef IMPASTO_HAVE_SIM
TEST(SimMatchTest, TruthArchiveRendersTheSimulatorsNoiseFreeFrames) {
  const auto basis_csv = SourceDir() / "calibration/basis/default_basis.csv";
  if (!std::filesystem::exists(basis_csv)) GTEST_SKIP() << "no " << basis_csv;
  sim::SceneConfig config;
  config.width = 64;
  config.height = 64;
  config.basis = basis_csv.string();
  config.lamps_at_infinity = true;
  config.write_clean = true;
  ASSERT_TRUE(sim::ApplyNoisePreset("none", &config.sensor).ok());
  auto simulated = sim::Simulate(config);
  ASSERT_TRUE(simulated.ok()) << simulated.error().ToString();
  const sim::Simulation& s = *simulated;
  ASSERT_TRUE(s.painting && s.inputs.basis);
  ASSERT_EQ(s.clean.size(), s.stack.frames.size());

  // The truth archive, built from the simulator's own painting.
  archive::Archive a;
  const int w = config.width, h = config.height;
  a.normal_x = imaging::ImageF(w, h, 1);
  a.normal_y = imaging::ImageF(w, h, 1);
  for (auto& c : a.coefficients) c = imaging::ImageF(w, h, 1);
  a.confidence = imaging::ImageF(w, h, 1, 1.0f);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      a.normal_x.at(x, y) = s.painting->normals.at(x, y, 0);
      a.normal_y.at(x, y) = s.painting->normals.at(x, y, 1);
      const Eigen::Vector3d& sigma = s.inputs.coefficients.at(s.painting->region.at(x, y));
      for (int k = 0; k < 3; ++k) a.coefficients[k].at(x, y) = static_cast<float>(sigma[k]);
    }
  }
  a.basis = *s.inputs.basis;
  a.specular = {true, config.gamma_rad, config.beta, config.refractive_index, "truth"};
  a.canvas_width_mm = w * config.pixel_pitch_mm;
  a.canvas_height_mm = h * config.pixel_pitch_mm;
  auto canvas = Canvas::FromArchive(a);
  ASSERT_TRUE(canvas.ok());
  auto camera = Camera::Create(View{}, canvas->width_mm(), canvas->height_mm(), w, h);
  ASSERT_TRUE(camera.ok());
  const ResponseSet response = CameraResponse(s.inputs.camera);
  const std::array<double, 3> white = sim::WhiteRgb(s.inputs);
  const double scale = s.exposure_e / s.gain_e_per_dn;

  double worst = 0.0;
  for (size_t j = 0; j < s.stack.frames.size(); ++j) {
    Lighting lighting;
    Light light;
    light.direction = s.inputs.lamps.lamps[j].direction;
    light.intensity = s.inputs.lamps.intensities[j];
    light.spd = s.inputs.illuminant;
    lighting.lights.push_back(light);
    auto img = Render(*canvas, MaterialFromArchive(a), lighting, *camera, response, {});
    ASSERT_TRUE(img.ok());
    const imaging::ImageF& clean = s.clean[j];
    for (int y = 0; y < h; ++y) {
      for (int x = 0; x < w; ++x) {
        for (int c = 0; c < 3; ++c) {
          const double signal = clean.at(x, y, c) - s.stack.black_level;
          const double want = scale * white[static_cast<size_t>(c)] * img->at(x, y, c);
          // Relative to the pixel's signal, floored at 1e-3 of full scale so a shadowed
          // pixel (signal ≈ 0) is held to an absolute bound instead.
          const double denom = std::max(std::abs(signal), 1e-3 * s.stack.white_level);
          worst = std::max(worst, std::abs(want - signal) / denom);
        }
      }
    }
  }
  std::printf("worst relative difference, %zu lamps at 64x64: %.3g\n", s.stack.frames.size(),
              worst);
  EXPECT_LT(worst, 1e-3);  // the bound; float frames carry ~6e-8 relative rounding
}
#else
TEST(SimMatchTest, TruthArchiveRendersTheSimulatorsNoiseFreeFrames) {
  GTEST_SKIP() << "impasto_sim is not built in this tree";
}
#endif

}  // namespace
}  // namespace impasto::render
