// The calibration issue's item 6 end to end: the simulator renders calibration captures with
// known truth (mirror spheres under each lamp, an exposure series of a grey wedge), the
// calibration tools measure them in-process, and the measurements must meet the issue's
// figures: light directions within 0.5°, lamp positions within 1 % of their distance, the
// linearity threshold within 1 %.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <optional>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "calib/geometry.h"
#include "calib/lights.h"
#include "calib/linearity.h"
#include "calib/sphere.h"
#include "sim/simulate.h"
#include "sim_camera.h"

namespace impasto {
namespace {

using nlohmann::json;

// A booth as a technician sets it up for light calibration: the booth9 rig (lamps 1 m from
// the canvas centre), a perspective camera 1.2 m above the canvas, and four 40 mm chrome
// balls near the corners of a 250 × 200 mm field, so the rays from the balls to a lamp
// spread over about 14° (two balls 90 mm apart give about 5°, too little to triangulate a
// lamp 1 m away to 1 %).  0.4 mm pixels keep the image small (625 × 500) while each ball is
// still 100 px across.
sim::SceneConfig SphereBooth() {
  sim::SceneConfig c;
  c.kind = sim::SceneKind::kSphere;
  c.width = 625;
  c.height = 500;
  c.pixel_pitch_mm = 0.4;
  c.camera_distance_mm = 1200.0;
  c.write_clean = false;
  c.sphere.diameter_mm = 40.0;
  c.sphere.centres_mm = {{-95.0, 70.0}, {95.0, 70.0}, {-95.0, -70.0}, {95.0, -70.0}};
  c.sphere.supersampling = 6;
  c.sphere.psf_sigma_px = 0.7;
  c.sphere.highlight_supersampling = 64;
  return c;
}

using integration::CameraOf;

struct SphereRun {
  sim::Simulation sim;
  calib::LightCalibration cal;
};

std::optional<SphereRun> RunSphere(const sim::SceneConfig& c) {
  auto sim = sim::Simulate(c);
  EXPECT_TRUE(sim.ok()) << sim.error().ToString();
  if (!sim.ok()) return std::nullopt;
  std::vector<calib::LightFrame> frames;
  for (const imaging::Frame& f : sim->stack.frames) {
    calib::LightFrame lf;
    lf.file = f.file;
    lf.lamp = f.lamp.name;
    lf.luminance = calib::Luminance(f.image, sim->stack.white_level);
    lf.clip_luminance = calib::ClipLuminance(f.image, sim->stack.white_level);
    frames.push_back(std::move(lf));
  }
  calib::LightsOptions opt;
  opt.camera = CameraOf(c);
  opt.sphere_diameter_mm = c.sphere.diameter_mm;
  auto cal = calib::CalibrateLights(frames, opt);
  EXPECT_TRUE(cal.ok()) << cal.error().ToString();
  if (!cal.ok()) return std::nullopt;
  return SphereRun{std::move(*sim), std::move(*cal)};
}

// The sphere scene is rendered and calibrated once for the tests below (about 5 s).
const std::optional<SphereRun>& CachedSphereRun() {
  static const std::optional<SphereRun> run = RunSphere(SphereBooth());
  return run;
}

TEST(CalibrationSim, SphereScenePerspectiveDirectionsWithinHalfADegree) {
  const auto& run = CachedSphereRun();
  ASSERT_TRUE(run.has_value());
  const auto& frames = run->sim.stack.frames;
  ASSERT_EQ(run->cal.lamps.size(), frames.size());
  double worst_sample_deg = 0.0, worst_centre_deg = 0.0, worst_position = 0.0;
  for (size_t j = 0; j < frames.size(); ++j) {
    const imaging::Lamp& truth = frames[j].lamp;
    ASSERT_TRUE(truth.position_mm.has_value());
    const calib::LampCalibration& lamp = run->cal.lamps[j];
    ASSERT_EQ(lamp.name, truth.name);
    ASSERT_EQ(lamp.samples.size(), 4u) << lamp.name;
    // Each sphere's direction against the true direction from its highlight point to the lamp.
    for (const calib::SphereSample& s : lamp.samples) {
      EXPECT_TRUE(s.highlight_fitted) << lamp.name << " sphere " << s.sphere_index + 1;
      const Eigen::Vector3d l = (*truth.position_mm - s.surface_mm).normalized();
      worst_sample_deg = std::max(worst_sample_deg, calib::AngleDeg(s.direction, l));
    }
    worst_centre_deg = std::max(worst_centre_deg, calib::AngleDeg(lamp.direction, truth.direction));
    ASSERT_TRUE(lamp.position_mm.has_value()) << lamp.name << ": " << lamp.note;
    worst_position = std::max(worst_position, (*lamp.position_mm - *truth.position_mm).norm() /
                                                  truth.position_mm->norm());
  }
  std::printf("sphere scene (perspective, 4 balls): worst sphere direction %.3f deg, worst "
              "lamp direction at the centre %.3f deg, worst position %.2f %% of distance\n",
              worst_sample_deg, worst_centre_deg, 100.0 * worst_position);
  // The calibration issue, item 6: directions within 0.5° (measured 0.057° per ball, 0.012°
  // at the canvas centre) and positions within 1 % of the lamp's distance (measured 0.53 %;
  // it was 4.5 % while the simulator blurred after pixel integration and the highlight was a
  // clipped plateau's centroid, 0.1 px off together: calibration_highlight_test.cpp).
  EXPECT_LT(worst_sample_deg, 0.5);
  EXPECT_LT(worst_centre_deg, 0.5);
  EXPECT_LT(worst_position, 0.01);
}

// The true outline of each ball (the perspective cone cut by the canvas plane, written by the
// simulator) against the fitted one: the radial elongation of a perspective sphere image is
// modelled by the ellipse fit, so the fitted semi-axes match the truth to 0.15 px (about a
// tenth of the blur; the earlier "0.4 px too long" was a comparison with the circle R/pitch).
TEST(CalibrationSim, SphereOutlineMatchesThePerspectiveEllipse) {
  const auto& run = CachedSphereRun();
  ASSERT_TRUE(run.has_value());
  const sim::Simulation* sim = &run->sim;
  imaging::ImageF brightest = calib::Luminance(sim->stack.frames[0].image, sim->stack.white_level);
  for (size_t j = 1; j < sim->stack.frames.size(); ++j) {
    const imaging::ImageF l = calib::Luminance(sim->stack.frames[j].image, sim->stack.white_level);
    for (size_t i = 0; i < l.sample_count(); ++i) {
      brightest.data()[i] = std::max(brightest.data()[i], l.data()[i]);
    }
  }
  auto outlines = calib::DetectSpheres(brightest, true, calib::SphereDetectOptions{}, "max");
  ASSERT_TRUE(outlines.ok()) << outlines.error().ToString();
  const json t = json::parse(sim->scene_truth_json);
  ASSERT_EQ(outlines->size(), t["spheres"].size());
  double worst_axis = 0.0, worst_centre = 0.0;
  for (const calib::SphereOutline& o : *outlines) {
    // Match by nearest true centre (the detector sorts by image position).
    const json* best = nullptr;
    double best_d = 1e30;
    for (const json& s : t["spheres"]) {
      const Eigen::Vector2d tc(s["outline"]["centre_px"][0], s["outline"]["centre_px"][1]);
      if ((tc - o.centre_px).norm() < best_d) best_d = (tc - o.centre_px).norm(), best = &s;
    }
    const json& to = (*best)["outline"];
    worst_centre = std::max(worst_centre, best_d);
    worst_axis = std::max({worst_axis, std::abs(o.semi_major_px - to["semi_major_px"].get<double>()),
                           std::abs(o.semi_minor_px - to["semi_minor_px"].get<double>())});
  }
  std::printf("sphere outlines: worst centre %.3f px, worst semi-axis %.3f px\n", worst_centre,
              worst_axis);
  EXPECT_LT(worst_centre, 0.15);
  EXPECT_LT(worst_axis, 0.15);
}

// The exposure series of a grey wedge (2 stops across the frame, 16 exposures, a sensor
// knee at 90 % of full well) through MeasureLinearity: the threshold where the response is
// 1 % below linear must match the sensor model's own (SensorModel::LinearityLimitDn) within
// the 1 % of the signal above black.
TEST(CalibrationSim, LinearityThresholdWithinOnePercentOfTheSensorModel) {
  sim::SceneConfig c;
  c.kind = sim::SceneKind::kLinearity;
  c.width = 240;
  c.height = 60;
  c.write_clean = false;
  c.sensor.knee_fraction = 0.9;
  auto sim = sim::Simulate(c);
  ASSERT_TRUE(sim.ok()) << sim.error().ToString();
  const json t = json::parse(sim->scene_truth_json);
  std::vector<calib::ExposureFrame> frames;
  for (size_t k = 0; k < sim->stack.frames.size(); ++k) {
    calib::ExposureFrame f;
    f.file = sim->stack.frames[k].file;
    f.exposure_ms = t["exposures"][k]["relative_exposure"].get<double>();
    f.image = sim->stack.frames[k].image;
    frames.push_back(std::move(f));
  }
  auto res = calib::MeasureLinearity(std::move(frames), std::nullopt, calib::LinearityOptions{});
  ASSERT_TRUE(res.ok()) << res.error().ToString();
  const double black = t["black_level_dn"];
  const double truth = t["linearity_limit_1pct_dn"];
  const double rel = (res->white_level - black) / (truth - black) - 1.0;
  std::printf("linearity: threshold %.1f DN, truth %.1f DN (black %.1f): %+.3f %%\n",
              res->white_level, truth, black, 100.0 * rel);
  EXPECT_LT(std::abs(rel), 0.01);  // the calibration issue, item 6
}

}  // namespace
}  // namespace impasto
