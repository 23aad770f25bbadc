// The calibration captures against their own truth: mirror-sphere highlights where the
// geometry puts them, the board's falloff, and the exposure series' linearity and knee.
#include <cmath>
#include <cstdio>
#include <numbers>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "sim/simulate.h"
#include "sim/test_util.h"

namespace impasto::sim {
namespace {

using nlohmann::json;

TEST(SphereScene, HighlightCentroidsGiveTheLampDirectionsWithinHalfADegree) {
  SceneConfig c;
  c.kind = SceneKind::kSphere;
  c.width = 680;   // 136 mm × 48 mm at 0.2 mm: both spheres (±45 mm, Ø 40 mm) in view
  c.height = 240;
  c.sphere.centres_mm = {{-45.0, 0.0}, {45.0, 0.0}};  // two balls (the default is four corners)
  c.write_clean = false;
  auto sim = Simulate(c);
  ASSERT_TRUE(sim.ok()) << sim.error().ToString();
  const json t = json::parse(sim->scene_truth_json);
  const auto white = static_cast<uint16_t>(sim->stack.white_level);
  double worst_deg = 0.0, worst_px = 0.0;
  for (size_t j = 0; j < sim->stack.frames.size(); ++j) {
    const auto& img = sim->stack.frames[j].image;
    for (size_t s = 0; s < 2; ++s) {
      const json& sphere = t["spheres"][s];
      const double cx = sphere["centre_pixel"][0], cy = sphere["centre_pixel"][1];
      const double r = sphere["radius_px"];
      double sx = 0.0, sy = 0.0, n = 0.0;
      for (int y = 0; y < img.height(); ++y) {
        for (int x = 0; x < img.width(); ++x) {
          if (std::hypot(x - cx, y - cy) < r - 1.0 && img.at(x, y, 1) == white) {
            sx += x;
            sy += y;
            n += 1.0;
          }
        }
      }
      ASSERT_GT(n, 0.0) << "lamp " << j << " sphere " << s << ": no saturated highlight";
      const json& h = t["lamps"][j]["highlights"][s];
      const double hx = h["pixel"][0], hy = h["pixel"][1];
      worst_px = std::max(worst_px, std::hypot(sx / n - hx, sy / n - hy));
      // What a calibration tool would do: normal from the centroid, mirror v = +z about it.
      const double nx = (sx / n - cx) / r, ny = -(sy / n - cy) / r;
      const double nz = std::sqrt(std::max(0.0, 1.0 - nx * nx - ny * ny));
      const Eigen::Vector3d normal(nx, ny, nz);
      const Eigen::Vector3d l = 2.0 * normal.z() * normal - Eigen::Vector3d(0, 0, 1);
      const Eigen::Vector3d truth(h["light_direction"][0], h["light_direction"][1],
                                  h["light_direction"][2]);
      worst_deg = std::max(worst_deg, std::acos(std::min(1.0, l.dot(truth))) * 180 / std::numbers::pi);
    }
  }
  std::printf("sphere highlights: worst centroid offset %.2f px, worst direction %.3f deg\n",
              worst_px, worst_deg);
  // The calibration issue's target is 0.5°; the images must carry the truth at least that well.
  EXPECT_LT(worst_deg, 0.5);
  EXPECT_LT(worst_px, 0.75);
}

TEST(WhiteScene, BoardFramesAreTheStackFramesWithADarkFrame) {
  SceneConfig c = testing::SmallScene(40);
  c.kind = SceneKind::kWhite;
  auto sim = Simulate(c);
  ASSERT_TRUE(sim.ok()) << sim.error().ToString();
  ASSERT_EQ(sim->stack.frames.size(), 9u);
  ASSERT_TRUE(sim->stack.dark.has_value());
  // TOP at the centre: 65 % of full well over the black level (exposure definition), to
  // float precision; AZ lamps at 45°: cos 45° of that.
  const double full = sim->stack.white_level - sim->stack.black_level;
  EXPECT_NEAR((sim->clean[0].at(20, 20, 1) - sim->stack.black_level) / full, 0.65, 0.002);
  EXPECT_NEAR((sim->clean[3].at(20, 20, 1) - sim->stack.black_level) / full,
              0.65 * std::cos(std::numbers::pi / 4), 0.002);
}

TEST(LinearityScene, CleanValuesScaleWithExposureAndTheKneeIsWhereTruthSaysIt) {
  SceneConfig c = testing::SmallScene(32);
  c.kind = SceneKind::kLinearity;
  c.sensor.knee_fraction = 0.9;
  auto sim = Simulate(c);
  ASSERT_TRUE(sim.ok()) << sim.error().ToString();
  const json t = json::parse(sim->scene_truth_json);
  const double black = sim->stack.black_level;
  const auto& ex = t["exposures"];
  ASSERT_EQ(ex.size(), static_cast<size_t>(c.linearity.steps));
  // Clean (pre-sensor) values are exactly proportional to exposure: 1e-5 relative (float).
  const double v0 = sim->clean[0].at(16, 16, 1) - black;
  for (size_t s = 1; s < ex.size(); ++s) {
    const double ratio = (sim->clean[s].at(16, 16, 1) - black) / v0;
    EXPECT_NEAR(ratio, ex[s]["relative_exposure"].get<double>(), 1e-5 * ratio);
  }
  // The sensor response: identity below the knee, 1 % short of linear at the reported limit.
  const SensorModel sensor(c.sensor);
  const double limit_dn = t["linearity_limit_1pct_dn"];
  const double knee_dn = t["knee_dn"];
  EXPECT_NEAR(knee_dn - black, 0.9 * (sim->stack.white_level - black), 1e-6);
  EXPECT_GT(limit_dn, knee_dn);
  EXPECT_LT(limit_dn, sim->stack.white_level);
  // Find the electrons e giving that response and check the deficit is 1 %.
  double lo = 0.0, hi = 2.0 * c.sensor.full_well_e;
  for (int it = 0; it < 200; ++it) {
    const double mid = 0.5 * (lo + hi);
    (sensor.CleanDn(sensor.Response(mid)) < limit_dn ? lo : hi) = mid;
  }
  EXPECT_NEAR((lo - sensor.Response(lo)) / lo, 0.01, 1e-6);
  // The brightest exposures clip at the white level.
  EXPECT_EQ(sim->stack.frames.back().image.at(16, 16, 1), sim->stack.white_level);
}

// The calibration scenes' keys are read from a scene file, and a bad value is an error
// naming the key (docs/simulator.md).
TEST(CalibScenes, SceneFileReadsPsfWedgeAndHighlightKeysAndNamesBadOnes) {
  SceneConfig c;
  ASSERT_TRUE(ApplySceneJson(R"({"scene": "sphere", "sphere": {"psf_sigma_px": 1.25,
      "highlight_supersampling": 32}, "linearity": {"wedge_stops": 0}})", "scene.json", &c)
                  .ok());
  EXPECT_EQ(c.kind, SceneKind::kSphere);
  EXPECT_DOUBLE_EQ(c.sphere.psf_sigma_px, 1.25);
  EXPECT_EQ(c.sphere.highlight_supersampling, 32);
  EXPECT_DOUBLE_EQ(c.linearity.wedge_stops, 0.0);
  EXPECT_EQ(c.sphere.centres_mm.size(), 4u);  // the four-corner layout by default
  for (const char* bad : {R"({"sphere": {"psf_sigma_px": -1}})",
                          R"({"sphere": {"highlight_supersampling": 0}})",
                          R"({"linearity": {"wedge_stops": "two"}})"}) {
    SceneConfig d;
    const Status st = ApplySceneJson(bad, "scene.json", &d);
    ASSERT_FALSE(st.ok()) << bad;
    const std::string text = st.error().ToString();
    const std::string key = std::string(bad).find("psf") != std::string::npos ? "sphere.psf_sigma_px"
                            : std::string(bad).find("highlight") != std::string::npos
                                ? "sphere.highlight_supersampling"
                                : "linearity.wedge_stops";
    EXPECT_NE(text.find(key), std::string::npos) << text;
    EXPECT_NE(text.find("scene.json"), std::string::npos) << text;
  }
}

}  // namespace
}  // namespace impasto::sim
