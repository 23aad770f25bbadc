#include "calib/lights.h"

#include <gtest/gtest.h>

#include <cmath>

#include "calib/test_render.h"

namespace impasto::calib {
namespace {

using testing::RenderLamp;
using testing::RenderSphere;
using testing::RenderSphereFrame;

constexpr double kRadiusMm = 19.05;  // 1.5-inch sphere, 95 px across at 0.4 mm per pixel

CameraModel BoothCamera(double distance_mm) {
  CameraModel c;
  c.width_px = 1000, c.height_px = 750, c.pixel_pitch_mm = 0.4, c.camera_distance_mm = distance_mm;
  return c;
}

std::vector<RenderSphere> FourSpheres() {
  std::vector<RenderSphere> s;
  for (double x : {-150.0, 150.0}) {
    for (double y : {-100.0, 100.0}) s.push_back({{x, y, kRadiusMm}, kRadiusMm});
  }
  return s;
}

// The booth's lamps (METHOD.md §2): TOP beside the camera and 8 azimuths at 45° incidence,
// here near the canvas (700 mm from its centre), the case the near-light model exists for.
std::vector<std::pair<std::string, Eigen::Vector3d>> BoothLamps() {
  std::vector<std::pair<std::string, Eigen::Vector3d>> l;
  l.push_back({"TOP", {0.0, 150.0, 1100.0}});
  for (int k = 0; k < 8; ++k) {
    const double az = k * M_PI / 4, inc = M_PI / 4, d = 700.0;
    l.push_back({"AZ" + std::to_string(k * 45),
                 {d * std::sin(inc) * std::cos(az), d * std::sin(inc) * std::sin(az),
                  d * std::cos(inc)}});
  }
  return l;
}

// Issue targets: light directions within 0.5°, lamp positions within 1 % of their distance,
// against the renderer's known lamps (perspective camera 1.5 m above the canvas).
TEST(CalibrateLights, NearLampsFromFourSpheresPerspective) {
  LightsOptions opt;
  opt.camera = BoothCamera(1500.0);
  opt.sphere_diameter_mm = 2 * kRadiusMm;
  std::vector<LightFrame> frames;
  const auto lamps = BoothLamps();
  for (const auto& [name, pos] : lamps) {
    frames.push_back({name + ".png", name,
                      RenderSphereFrame(opt.camera, FourSpheres(), {RenderLamp{pos}})});
  }
  auto cal = CalibrateLights(frames, opt);
  ASSERT_TRUE(cal.ok()) << cal.error().ToString();
  ASSERT_EQ(cal->lamps.size(), lamps.size());
  double worst_dir = 0.0, worst_pos = 0.0;
  for (size_t i = 0; i < lamps.size(); ++i) {
    const LampCalibration& l = cal->lamps[i];
    ASSERT_EQ(l.samples.size(), 4u) << l.name;
    for (const SphereSample& s : l.samples) {
      const Eigen::Vector3d truth = (lamps[i].second - s.surface_mm).normalized();
      worst_dir = std::max(worst_dir, AngleDeg(truth, s.direction));
    }
    worst_dir = std::max(worst_dir, AngleDeg(lamps[i].second.normalized(), l.direction));
    ASSERT_TRUE(l.position_mm.has_value()) << l.name << ": " << l.note;
    worst_pos = std::max(worst_pos, (*l.position_mm - lamps[i].second).norm() / lamps[i].second.norm());
  }
  std::printf("worst direction error %.3f deg, worst position error %.3f %%\n", worst_dir,
              100 * worst_pos);
  EXPECT_LT(worst_dir, 0.5);   // issue item 6: 0.5°
  EXPECT_LT(worst_pos, 0.01);  // issue item 6: 1 % of the lamp's distance
}

// Distant lamps and an orthographic camera: every sphere sees the same direction; the
// result is a direction only (no position), within 0.5°.
TEST(CalibrateLights, DistantLampsOrthographicGiveDirectionsOnly) {
  LightsOptions opt;
  opt.camera = BoothCamera(0.0);
  opt.sphere_diameter_mm = 2 * kRadiusMm;
  std::vector<LightFrame> frames;
  std::vector<Eigen::Vector3d> dirs;
  for (int k = 0; k < 8; ++k) {
    const double az = k * M_PI / 4 + 0.3, inc = (30.0 + 5 * k) * M_PI / 180;
    dirs.emplace_back(std::sin(inc) * std::cos(az), std::sin(inc) * std::sin(az), std::cos(inc));
    frames.push_back({"L" + std::to_string(k) + ".png", "L" + std::to_string(k),
                      RenderSphereFrame(opt.camera, FourSpheres(), {RenderLamp{dirs.back(), true}})});
  }
  auto cal = CalibrateLights(frames, opt);
  ASSERT_TRUE(cal.ok()) << cal.error().ToString();
  for (size_t k = 0; k < dirs.size(); ++k) {
    EXPECT_LT(AngleDeg(dirs[k], cal->lamps[k].direction), 0.5) << cal->lamps[k].name;
    EXPECT_FALSE(cal->lamps[k].position_mm.has_value()) << cal->lamps[k].name;
  }
}

// One sphere moved between rounds of the lamps (TOP@k, AZ0@k for k = 1..3) fits AZ0's
// position too (1 % of its distance); each round's outline comes from its own frames.
TEST(CalibrateLights, OneSphereMovedBetweenRoundsFitsPosition) {
  LightsOptions opt;
  opt.camera = BoothCamera(1500.0);
  opt.sphere_diameter_mm = 2 * kRadiusMm;
  const Eigen::Vector3d lamp(495.0, 0.0, 495.0), top(0.0, 150.0, 1100.0);
  std::vector<LightFrame> frames;
  int round = 0;
  for (const Eigen::Vector3d& c : {Eigen::Vector3d(-150, -100, kRadiusMm), Eigen::Vector3d(150, 100, kRadiusMm),
                                   Eigen::Vector3d(-150, 100, kRadiusMm)}) {
    const std::string k = std::to_string(++round);
    frames.push_back({"AZ0@" + k + ".png", "AZ0",
                      RenderSphereFrame(opt.camera, {{c, kRadiusMm}}, {RenderLamp{lamp}}), k});
    frames.push_back({"TOP@" + k + ".png", "TOP",
                      RenderSphereFrame(opt.camera, {{c, kRadiusMm}}, {RenderLamp{top}}), k});
  }
  auto cal = CalibrateLights(frames, opt);
  ASSERT_TRUE(cal.ok()) << cal.error().ToString();
  ASSERT_EQ(cal->lamps.size(), 2u);
  ASSERT_EQ(cal->lamps[0].samples.size(), 3u);
  ASSERT_TRUE(cal->lamps[0].position_mm.has_value());
  EXPECT_LT((*cal->lamps[0].position_mm - lamp).norm(), 0.01 * lamp.norm());  // 1 %
}

// Item 7: a frame without a sphere is an error naming that frame.
TEST(CalibrateLights, NoSphereNamesTheFrame) {
  LightsOptions opt;
  opt.camera = BoothCamera(1500.0);
  imaging::ImageF blank(1000, 750, 1, 0.6f);
  for (int x = 0; x < 1000; ++x) blank.at(x, 10) = 0.1f;  // a line, not a disc
  auto cal = CalibrateLights({{"AZ090.png", "AZ090", blank}}, opt);
  ASSERT_FALSE(cal.ok());
  EXPECT_EQ(cal.error().code, ErrorCode::kNotFound);
  EXPECT_NE(cal.error().where.find("AZ090.png"), std::string::npos) << cal.error().ToString();
}

// Item 7: two lamps lit at once put two highlights on a sphere: error naming the frame.
TEST(CalibrateLights, TwoHighlightsNamesTheFrame) {
  LightsOptions opt;
  opt.camera = BoothCamera(1500.0);
  auto two = RenderSphereFrame(opt.camera, FourSpheres(),
                               {RenderLamp{{495, 0, 495}}, RenderLamp{{-495, 0, 495}}});
  auto top = RenderSphereFrame(opt.camera, FourSpheres(), {RenderLamp{{0, 150, 1100}}});
  auto cal = CalibrateLights({{"AZ000.png", "AZ000", two}, {"TOP.png", "TOP", top}}, opt);
  ASSERT_FALSE(cal.ok());
  EXPECT_NE(cal.error().message.find("two highlights"), std::string::npos);
  EXPECT_NE(cal.error().where.find("AZ000.png"), std::string::npos) << cal.error().ToString();
}

// A lit sphere with the lamp off (no highlight) is an error naming frame and sphere.
TEST(CalibrateLights, NoHighlightNamesTheFrame) {
  LightsOptions opt;
  opt.camera = BoothCamera(1500.0);
  auto dark = RenderSphereFrame(opt.camera, FourSpheres(), {});
  auto lit = RenderSphereFrame(opt.camera, FourSpheres(), {RenderLamp{{495, 0, 495}}});
  auto cal = CalibrateLights({{"AZ000.png", "AZ000", lit}, {"TOP.png", "TOP", dark}}, opt);
  ASSERT_FALSE(cal.ok());
  EXPECT_NE(cal.error().where.find("TOP.png (sphere 1)"), std::string::npos) << cal.error().ToString();
}

}  // namespace
}  // namespace impasto::calib
