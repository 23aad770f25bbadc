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
  c.sphere.supersampling = 8;
  c.sphere.psf_sigma_px = 1.0;
  return c;
}

calib::CameraModel CameraOf(const sim::SceneConfig& c) {
  calib::CameraModel cam;
  cam.width_px = c.width;
  cam.height_px = c.height;
  cam.pixel_pitch_mm = c.pixel_pitch_mm;
  cam.camera_distance_mm = c.camera_distance_mm;
  return cam;
}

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

TEST(CalibrationSim, SphereScenePerspectiveMeetsDirectionAndPositionTargets) {
  const sim::SceneConfig c = SphereBooth();
  auto run = RunSphere(c);
  ASSERT_TRUE(run.has_value());
  const auto& frames = run->sim.stack.frames;
  ASSERT_EQ(run->cal.lamps.size(), frames.size());
  {
    const json t = json::parse(run->sim.scene_truth_json);
    std::printf("DBG spheres %s\nDBG lamp0 %s\nDBG lamp1 %s\n", t["spheres"].dump().c_str(), t["lamps"][0].dump().c_str(), t["lamps"][1].dump().c_str());
  }
  double worst_sample_deg = 0.0, worst_centre_deg = 0.0, worst_position = 0.0;
  for (size_t j = 0; j < frames.size(); ++j) {
    const imaging::Lamp& truth = frames[j].lamp;
    ASSERT_TRUE(truth.position_mm.has_value());
    const calib::LampCalibration& lamp = run->cal.lamps[j];
    ASSERT_EQ(lamp.name, truth.name);
    ASSERT_EQ(lamp.samples.size(), 4u) << lamp.name;
    // Each sphere's direction against the true direction from its highlight point to the lamp.
    for (const calib::SphereSample& s : lamp.samples) {
      const Eigen::Vector3d l = (*truth.position_mm - s.surface_mm).normalized();
      worst_sample_deg = std::max(worst_sample_deg, calib::AngleDeg(s.direction, l));
    }
    worst_centre_deg = std::max(worst_centre_deg, calib::AngleDeg(lamp.direction, truth.direction));
    if (j < 2) {
      for (const calib::SphereSample& s : lamp.samples) {
        std::printf("DBG %s f%d: c=(%.2f %.2f) a=%.3f b=%.3f ang=%.3f | centre_mm %.2f %.2f %.2f hl %.2f %.2f\n",
                    lamp.name.c_str(), s.sphere_index, s.outline.centre_px.x(), s.outline.centre_px.y(),
                    s.outline.semi_major_px, s.outline.semi_minor_px, s.outline.major_angle_rad,
                    s.centre_mm.x(), s.centre_mm.y(), s.centre_mm.z(), s.highlight_px.x(), s.highlight_px.y());
      }
      std::printf("DBG truth %s\n", run->sim.scene_truth_json.substr(0, 0).c_str());
    }
    ASSERT_TRUE(lamp.position_mm.has_value()) << lamp.name << ": " << lamp.note;
    worst_position = std::max(worst_position, (*lamp.position_mm - *truth.position_mm).norm() /
                                                  truth.position_mm->norm());
  }
  std::printf("sphere scene (perspective, 4 balls): worst sphere direction %.3f deg, worst "
              "lamp direction at the centre %.3f deg, worst position %.2f %% of distance\n",
              worst_sample_deg, worst_centre_deg, 100.0 * worst_position);
  // The calibration issue, item 6: directions within 0.5°, positions within 1 %.
  EXPECT_LT(worst_sample_deg, 0.5);
  EXPECT_LT(worst_centre_deg, 0.5);
  EXPECT_LT(worst_position, 0.01);
}

}  // namespace
}  // namespace impasto
