// Test-only renderer of calibration captures with known truth: mirror spheres on a lit
// background under one point lamp (or a distant one).  Independent of the code under test
// except for the camera model's ray formula, which geometry_test checks against projection.
#pragma once

#include <algorithm>
#include <cmath>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "calib/geometry.h"
#include "imaging/image.h"

namespace impasto::calib::testing {

struct RenderSphere {
  Eigen::Vector3d centre_mm;
  double radius_mm;
};

struct RenderLamp {
  Eigen::Vector3d position_mm;  // or a direction when distant
  bool distant = false;
  double sigma_deg = 2.0;       // angular radius of the lamp's image (Gaussian sigma)
  double peak = 20.0;           // lamp radiance in the mirror, card = 0.6; clipped at 1
};

// Luminance frame, 1 = white level.  The card (z = 0) reads `background` where every lamp
// reaches it (a fraction of it where spheres shadow some lamps); a sphere is a mirror of
// reflectance `mirror` showing the lamps, the card (reflected rays going down) or the dark
// booth (`environment`).  Each pixel is the mean of ss×ss sub-samples (a box filter, as a
// sensor pixel integrates), then clipped at 1.
inline imaging::ImageF RenderSphereFrame(const CameraModel& cam,
                                         const std::vector<RenderSphere>& spheres,
                                         const std::vector<RenderLamp>& lamps,
                                         double background = 0.6, double environment = 0.04,
                                         int ss = 4, double mirror = 0.6) {
  auto card = [&](const Eigen::Vector3d& p) {
    if (lamps.empty()) return background;
    int lit = 0;
    for (const RenderLamp& l : lamps) {
      const Eigen::Vector3d to = l.distant ? l.position_mm.normalized() : (l.position_mm - p).normalized();
      bool blocked = false;
      for (const RenderSphere& s : spheres) blocked |= IntersectSphere(Ray{p, to}, s.centre_mm, s.radius_mm).has_value();
      lit += !blocked;
    }
    return background * lit / static_cast<double>(lamps.size());
  };
  auto trace = [&](const Eigen::Vector2d& px) {
    const Ray ray = PixelRay(cam, px);
    double best_t = 1e300;
    const RenderSphere* hit_sphere = nullptr;
    Eigen::Vector3d hit;
    for (const RenderSphere& s : spheres) {
      auto h = IntersectSphere(ray, s.centre_mm, s.radius_mm);
      if (h && (*h - ray.origin).norm() < best_t) best_t = (*h - ray.origin).norm(), hit = *h, hit_sphere = &s;
    }
    if (!hit_sphere) return card(ray.origin - ray.origin.z() / ray.direction.z() * ray.direction);
    const Eigen::Vector3d n = (hit - hit_sphere->centre_mm) / hit_sphere->radius_mm;
    const Eigen::Vector3d v = -ray.direction;
    const Eigen::Vector3d refl = 2.0 * n.dot(v) * n - v;
    double value = environment;
    if (refl.z() < 0.0) value = mirror * card(hit - hit.z() / refl.z() * refl);
    for (const RenderLamp& l : lamps) {
      const Eigen::Vector3d to = l.distant ? l.position_mm.normalized() : (l.position_mm - hit).normalized();
      const double ang_deg = std::atan2(refl.cross(to).norm(), refl.dot(to)) * 180.0 / M_PI;
      value += l.peak * std::exp(-0.5 * std::pow(ang_deg / l.sigma_deg, 2));
    }
    return value;
  };
  // One sample per pixel everywhere (the card and its shadows vary slowly), ss×ss where a
  // sphere's silhouette or highlight may fall.
  imaging::ImageF im(cam.width_px, cam.height_px, 1);
  std::vector<char> fine(static_cast<size_t>(cam.width_px) * cam.height_px, 0);
  for (const RenderSphere& s : spheres) {
    const Eigen::Vector2d c = Project(cam, s.centre_mm);
    const double depth = cam.orthographic() ? 1.0 : cam.camera_distance_mm - s.centre_mm.z();
    const double r_px = cam.orthographic() ? s.radius_mm / cam.pixel_pitch_mm
                                           : s.radius_mm * cam.focal_px() / depth;
    for (int y = std::max(0, static_cast<int>(c.y() - 1.3 * r_px - 3));
         y <= std::min(cam.height_px - 1, static_cast<int>(c.y() + 1.3 * r_px + 3)); ++y) {
      for (int x = std::max(0, static_cast<int>(c.x() - 1.3 * r_px - 3));
           x <= std::min(cam.width_px - 1, static_cast<int>(c.x() + 1.3 * r_px + 3)); ++x) {
        fine[static_cast<size_t>(y) * cam.width_px + x] = 1;
      }
    }
  }
  for (int y = 0; y < cam.height_px; ++y) {
    for (int x = 0; x < cam.width_px; ++x) {
      const int n = fine[static_cast<size_t>(y) * cam.width_px + x] ? ss : 1;
      double sum = 0.0;
      for (int j = 0; j < n; ++j) {
        for (int i = 0; i < n; ++i) sum += trace({x - 0.5 + (i + 0.5) / n, y - 0.5 + (j + 0.5) / n});
      }
      im.at(x, y) = static_cast<float>(std::min(1.0, sum / (n * n)));
    }
  }
  return im;
}

}  // namespace impasto::calib::testing
