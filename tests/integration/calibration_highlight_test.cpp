// Where a lamp's image sits on a mirror ball, three ways, for the simulator's booth of four
// 40 mm balls (perspective camera 1.2 m up, lamps 1 m away, 0.4 mm pixels, lens PSF 0.7 px):
//  * an independent closed form — Fermat: the mirror point minimises the path camera → ball →
//    lamp centre (a convex mirror), solved by golden-section search in the plane of camera,
//    ball centre and lamp — against the simulator's truth pixel;
//  * the exact centroid of the extended lamp's image (a fine grid of rays), against it;
//  * the centroid of the rendered, unsaturated frame, and FindHighlight on the saturated one.
// These pin the 0.1 px bias that made lamp positions 4.5 % off: a lens blur applied after
// pixel integration (0.06 px) and the clipped plateau's centroid (0.03 px), not geometry.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "calib/geometry.h"
#include "calib/sphere.h"
#include "sim/simulate.h"
#include "sim_camera.h"

namespace impasto {
namespace {

using nlohmann::json;
constexpr double kRadiusMm = 20.0;

sim::SceneConfig Booth(bool saturated) {
  sim::SceneConfig c;
  c.kind = sim::SceneKind::kSphere;
  c.width = 625;
  c.height = 500;
  c.pixel_pitch_mm = 0.4;
  c.camera_distance_mm = 1200.0;
  c.sphere.diameter_mm = 2.0 * kRadiusMm;
  c.write_clean = !saturated;
  if (!saturated) {  // the lamp's image peaks near half of full well: its centroid is exact
    EXPECT_TRUE(sim::ApplyNoisePreset("none", &c.sensor).ok());
    c.sensor.exposure_fraction = 0.0004;
  }
  return c;
}

using integration::CameraOf;

Eigen::Vector3d Vec3(const json& j) { return {j[0].get<double>(), j[1].get<double>(), j[2].get<double>()}; }
Eigen::Vector2d Vec2(const json& j) { return {j[0].get<double>(), j[1].get<double>()}; }

// Fermat's principle for a convex mirror: X = C + R (cos t a + sin t b) in the plane through
// the camera O, the centre C and the lamp L, minimising |O − X| + |X − L|.
Eigen::Vector3d FermatPoint(const Eigen::Vector3d& o, const Eigen::Vector3d& l,
                            const Eigen::Vector3d& c, double r) {
  const Eigen::Vector3d a = ((o - c).normalized() + (l - c).normalized()).normalized();
  const Eigen::Vector3d b = ((o - c) - (o - c).dot(a) * a).normalized();
  auto path = [&](double t) {
    const Eigen::Vector3d x = c + r * (std::cos(t) * a + std::sin(t) * b);
    return (o - x).norm() + (x - l).norm();
  };
  const double g = 0.5 * (std::sqrt(5.0) - 1.0);
  double lo = -0.5, hi = 0.5;
  for (int i = 0; i < 100; ++i) {
    const double m1 = hi - g * (hi - lo), m2 = lo + g * (hi - lo);
    if (path(m1) < path(m2)) {
      hi = m2;
    } else {
      lo = m1;
    }
  }
  const double t = 0.5 * (lo + hi);
  return c + r * (std::cos(t) * a + std::sin(t) * b);
}

// Centroid of the region where the mirrored ray meets the lamp's ball (radius a), over an
// n × n grid of rays across ±2 px around `px`.
Eigen::Vector2d LampImageCentroid(const calib::CameraModel& cam, const Eigen::Vector3d& centre,
                                  const Eigen::Vector3d& lamp, double a, const Eigen::Vector2d& px,
                                  int n) {
  Eigen::Vector2d sum(0.0, 0.0);
  int hits = 0;
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      const Eigen::Vector2d q = px + Eigen::Vector2d(4.0 * (i + 0.5) / n - 2.0, 4.0 * (j + 0.5) / n - 2.0);
      const calib::Ray ray = calib::PixelRay(cam, q);
      const auto hit = calib::IntersectSphere(ray, centre, kRadiusMm);
      if (!hit) continue;
      const Eigen::Vector3d nrm = (*hit - centre) / kRadiusMm;
      const Eigen::Vector3d refl = ray.direction - 2.0 * ray.direction.dot(nrm) * nrm;
      const Eigen::Vector3d to_lamp = lamp - *hit;
      const double along = to_lamp.dot(refl);
      if (along > 0.0 && (to_lamp - along * refl).norm() <= a) sum += q, ++hits;
    }
  }
  return sum / std::max(hits, 1);
}

TEST(SphereHighlight, TruthIsTheFermatMirrorPointAndTheLampImageIsCentredOnIt) {
  sim::SceneConfig c = Booth(true);
  c.width = 16;  // the truth does not depend on the pixels: render a tiny frame
  c.height = 16;
  auto s = sim::Simulate(c);
  ASSERT_TRUE(s.ok()) << s.error().ToString();
  c.width = 625, c.height = 500;  // the truth's pixels refer to the 16 px frame; recompute
  const json t = json::parse(s->scene_truth_json);
  const calib::CameraModel cam = CameraOf(c);
  const Eigen::Vector3d eye(0.0, 0.0, c.camera_distance_mm);
  double worst_mm = 0.0, worst_image_px = 0.0;
  for (size_t j = 0; j < s->stack.frames.size(); ++j) {
    const Eigen::Vector3d lamp = *s->stack.frames[j].lamp.position_mm;
    for (size_t k = 0; k < t["spheres"].size(); ++k) {
      const Eigen::Vector3d centre = Vec3(t["spheres"][k]["centre_mm"]);
      const Eigen::Vector3d truth = Vec3(t["lamps"][j]["highlights"][k]["point_mm"]);
      const Eigen::Vector3d fermat = FermatPoint(eye, lamp, centre, kRadiusMm);
      worst_mm = std::max(worst_mm, (truth - fermat).norm());
      const Eigen::Vector2d px = calib::Project(cam, truth);
      const Eigen::Vector2d img = LampImageCentroid(cam, centre, lamp, c.sphere.lamp_radius_mm, px, 400);
      worst_image_px = std::max(worst_image_px, (img - px).norm());
    }
  }
  std::printf("mirror point vs Fermat: %.2e mm; lamp image centroid vs mirror point: %.4f px\n",
              worst_mm, worst_image_px);
  EXPECT_LT(worst_mm, 1e-4);  // 1e-4 mm = 0.00025 px: both converge far below that
  // The lamp (a 25 mm ball at 1 m) seen in a convex mirror is not exactly symmetric about its
  // centre's image: measured 0.0022 px, a tenth of what a 1 % position needs.  Bound 0.005.
  EXPECT_LT(worst_image_px, 0.005);
}

TEST(SphereHighlight, RenderedAndDetectedHighlightsMatchTheMirrorPoint) {
  double worst_render_px = 0.0, worst_detect_px = 0.0;
  for (bool saturated : {false, true}) {
    const sim::SceneConfig c = Booth(saturated);
    auto s = sim::Simulate(c);
    ASSERT_TRUE(s.ok()) << s.error().ToString();
    const json t = json::parse(s->scene_truth_json);
    const double white = s->stack.white_level, black = s->stack.black_level;
    for (size_t j = 0; j < s->stack.frames.size(); ++j) {
      const imaging::ImageU16& frame = s->stack.frames[j].image;
      const imaging::ImageF lum = calib::Luminance(frame, white);
      const double clip = calib::ClipLuminance(frame, white);
      for (size_t k = 0; k < t["spheres"].size(); ++k) {
        const Eigen::Vector2d truth = Vec2(t["lamps"][j]["highlights"][k]["pixel"]);
        if (!saturated) {  // centroid above black of the clean frame, 15 × 15 px around it
          Eigen::Vector2d sum(0.0, 0.0);
          double sw = 0.0;
          for (int y = static_cast<int>(truth.y()) - 7; y <= static_cast<int>(truth.y()) + 7; ++y) {
            for (int x = static_cast<int>(truth.x()) - 7; x <= static_cast<int>(truth.x()) + 7; ++x) {
              double v = 0.0;
              for (int ch = 0; ch < 3; ++ch) v += s->clean[j].at(x, y, ch) - black;
              sum += v * Eigen::Vector2d(x, y), sw += v;
            }
          }
          worst_render_px = std::max(worst_render_px, (sum / sw - truth).norm());
          continue;
        }
        calib::SphereOutline o;  // the true outline: this measures the highlight alone
        o.centre_px = Vec2(t["spheres"][k]["outline"]["centre_px"]);
        o.semi_major_px = t["spheres"][k]["outline"]["semi_major_px"];
        o.semi_minor_px = t["spheres"][k]["outline"]["semi_minor_px"];
        o.major_angle_rad = t["spheres"][k]["outline"]["major_angle_rad"];
        auto h = calib::FindHighlight(lum, o, {}, "frame", static_cast<int>(k), clip);
        ASSERT_TRUE(h.ok()) << h.error().ToString();
        EXPECT_TRUE(h->fitted) << "lamp " << j << " sphere " << k;
        worst_detect_px = std::max(worst_detect_px, (h->centre_px - truth).norm());
      }
    }
  }
  std::printf("highlight: rendered centroid %.4f px, FindHighlight %.4f px from the mirror "
              "point\n", worst_render_px, worst_detect_px);
  // Rendered: measured 0.0022 px (the lamp image's own asymmetry); it was 0.06 px when the
  // blur came after pixel integration.  Detected on the clipped frames with shot and read
  // noise: measured about 0.004 px (the plateau's centroid was 0.03 px off).  0.01 px on a
  // 50 px ball is 0.01° per ball, about 0.4 % of a lamp's distance with this ray spread.
  EXPECT_LT(worst_render_px, 0.005);
  EXPECT_LT(worst_detect_px, 0.01);
}

}  // namespace
}  // namespace impasto
