// Mirror spheres on a matte grey card under each lamp, for light-direction and lamp-position
// calibration (calibration issue item 6).  Ray cast per sub-sample: a camera ray either hits
// a sphere (perfect mirror: it then sees the lamp's disc, the lit card, or the black booth)
// or the card (Lambertian, with the spheres' cast shadows).  Several spheres at known places
// (by default four near the canvas corners) let a tool triangulate near lamps; the lamp's
// image in each goes through the lens before the pixel, so its centroid is exact.
#include <algorithm>
#include <cmath>
#include <numbers>
#include <vector>

#include <nlohmann/json.hpp>
#include <tbb/parallel_for.h>

#include "sim/calib_scenes.h"
#include "sim/simulate.h"

namespace impasto::sim {
namespace {

using nlohmann::json;
constexpr double kPi = std::numbers::pi;

struct Sphere {
  Eigen::Vector3d centre;
  double radius;
};

// Nearest intersection t > 0 of o + t d (d unit) with the sphere, or −1.
double Hit(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const Sphere& s) {
  const Eigen::Vector3d oc = o - s.centre;
  const double b = oc.dot(d);
  const double disc = b * b - (oc.squaredNorm() - s.radius * s.radius);
  if (disc < 0.0) return -1.0;
  const double q = std::sqrt(disc);
  if (-b - q > 1e-9) return -b - q;
  if (-b + q > 1e-9) return -b + q;
  return -1.0;
}

struct SceneView {
  const SceneConfig& c;
  const imaging::Lamp& lamp;
  std::vector<Sphere> spheres;
  double lamp_radiance;  // signal of the lamp seen in a perfect mirror (normalised units)
  double cos_angular_radius;  // lamps at infinity: the cone the lamp fills

  // Normalised signal of the card at p (z = 0): cos θ · falloff · ρ, 0 in a cast shadow.
  double Card(const Eigen::Vector3d& p) const {
    const LampAt la = LampAtPoint(lamp, p);
    for (const Sphere& s : spheres) {
      const double t = Hit(p, la.l, s);
      const double t_max = lamp.position_mm ? (*lamp.position_mm - p).norm() : 1e30;
      if (t > 0.0 && t < t_max) return 0.0;
    }
    return std::max(0.0, la.l.z()) * la.falloff * c.sphere.background_reflectance;
  }

  // Whether the ray from x along r (unit) sees the lamp.
  bool SeesLamp(const Eigen::Vector3d& x, const Eigen::Vector3d& r) const {
    if (!lamp.position_mm) return r.dot(lamp.direction) >= cos_angular_radius;
    const Eigen::Vector3d to_lamp = *lamp.position_mm - x;
    const double along = to_lamp.dot(r);
    if (along <= 0.0) return false;
    return (to_lamp - along * r).norm() <= c.sphere.lamp_radius_mm;
  }

  // Normalised signal along the camera ray o + t d; *saw_lamp is set when the ray sees the lamp.
  double Trace(const Eigen::Vector3d& o, const Eigen::Vector3d& d, bool* saw_lamp) const {
    double best_t = 1e30;
    const Sphere* hit = nullptr;
    for (const Sphere& s : spheres) {
      const double t = Hit(o, d, s);
      if (t > 0.0 && t < best_t) {
        best_t = t;
        hit = &s;
      }
    }
    if (!hit) {
      const double t = -o.z() / d.z();
      return Card(o + t * d);
    }
    const Eigen::Vector3d x = o + best_t * d;
    const Eigen::Vector3d n = (x - hit->centre) / hit->radius;
    const Eigen::Vector3d r = d - 2.0 * d.dot(n) * n;  // mirror reflection
    const double rho = c.sphere.mirror_reflectance;
    if (SeesLamp(x, r)) {
      *saw_lamp = true;
      return rho * lamp_radiance;
    }
    if (r.z() < 0.0) {  // the reflected ray lands on the card (one bounce)
      const double t = -x.z() / r.z();
      return rho * Card(x + t * r);
    }
    return 0.0;  // the black booth
  }

  // Mean signal over pixel (x, y) from n × n sub-samples on a regular grid of its footprint
  // on the canvas plane; *saw_lamp is set when any of them sees the lamp.  With `lamp_samples`
  // the samples that see the lamp are left out of the mean and returned as point samples
  // instead (weight: signal × 1/n² of the pixel's area), for SplatThroughPsf.
  double PixelMean(int x, int y, int n, bool* saw_lamp,
                   std::vector<PointSample>* lamp_samples = nullptr) const {
    const double pitch = c.pixel_pitch_mm;
    const Eigen::Vector3d p = PixelToCanvasMm(x, y, c.width, c.height, pitch);
    double sum = 0.0;
    for (int sy = 0; sy < n; ++sy) {
      for (int sx = 0; sx < n; ++sx) {
        const double u = (sx + 0.5) / n - 0.5, w = (sy + 0.5) / n - 0.5;  // image y down
        const Eigen::Vector3d q = p + Eigen::Vector3d(u, -w, 0.0) * pitch;
        Eigen::Vector3d o, d;
        if (c.camera_distance_mm > 0.0) {
          o = Eigen::Vector3d(0.0, 0.0, c.camera_distance_mm);
          d = (q - o).normalized();
        } else {
          o = Eigen::Vector3d(q.x(), q.y(), 10.0 * c.sphere.diameter_mm + 100.0);
          d = Eigen::Vector3d(0.0, 0.0, -1.0);
        }
        bool lamp_here = false;
        const double v = Trace(o, d, &lamp_here);
        *saw_lamp |= lamp_here;
        if (lamp_here && lamp_samples) {
          lamp_samples->push_back({x + u, y + w, v / (n * n)});
        } else {
          sum += v;
        }
      }
    }
    return sum / (n * n);
  }
};

// Image position (0-based, pixel centres at integers, y down) of a canvas-frame point: the
// pinhole at (0, 0, D) with focal length D / pitch (the pitch is the pixel's footprint on
// z = 0), or the orthographic projection when D = 0.  A point above the canvas (a highlight
// on a sphere) lands further out than its x, y in perspective: by the factor D / (D − z).
Eigen::Vector2d ProjectPx(const SceneConfig& c, const Eigen::Vector3d& p) {
  const double scale = c.camera_distance_mm > 0.0
                           ? c.camera_distance_mm / (c.camera_distance_mm - p.z())
                           : 1.0;
  return {scale * p.x() / c.pixel_pitch_mm + 0.5 * c.width - 0.5,
          0.5 * c.height - scale * p.y() / c.pixel_pitch_mm - 0.5};
}

// The sphere's true outline in the image.  Orthographic: a circle of radius R / pitch about
// the centre's image.  Perspective: the cone of rays from the pinhole O tangent to the
// sphere (half-angle α, sin α = R / |C − O|) cut by the plane z = 0 is an ellipse whose major
// axis is radial (along the centre's image direction).  In the plane through the optical
// axis and C, the tangent rays make angles θ ∓ α with the axis (θ = angle of C − O from the
// downward axis), so they meet z = 0 at radial distances D tan(θ ∓ α): the ends of the major
// axis.  The minor semi-axis is the half-chord of the conic at the ellipse's centre ρ_c:
// with u = (ρ_c, y, −D) and a = (sin θ, 0, −cos θ), (u·a)² = cos²α |u|² gives y.
json OutlineTruth(const SceneConfig& c, const Sphere& s) {
  const double pitch = c.pixel_pitch_mm;
  if (!(c.camera_distance_mm > 0.0)) {
    const Eigen::Vector2d px = ProjectPx(c, Eigen::Vector3d(s.centre.x(), s.centre.y(), 0.0));
    return {{"centre_px", {px.x(), px.y()}}, {"semi_major_px", s.radius / pitch},
            {"semi_minor_px", s.radius / pitch}, {"major_angle_rad", 0.0}};
  }
  const double d_mm = c.camera_distance_mm;
  const Eigen::Vector3d oc = s.centre - Eigen::Vector3d(0.0, 0.0, d_mm);
  const double rho = std::hypot(oc.x(), oc.y());
  const double theta = std::atan2(rho, -oc.z());
  const double alpha = std::asin(std::min(1.0, s.radius / oc.norm()));
  const double rho1 = d_mm * std::tan(theta - alpha), rho2 = d_mm * std::tan(theta + alpha);
  const double rho_c = 0.5 * (rho1 + rho2);
  const double ua = rho_c * std::sin(theta) + d_mm * std::cos(theta);
  const double cos_a = std::cos(alpha);
  const double minor_mm = std::sqrt(std::max(0.0, ua * ua / (cos_a * cos_a) - rho_c * rho_c - d_mm * d_mm));
  // Radial unit vector in the canvas plane (any direction for a sphere on the axis).
  const Eigen::Vector2d radial = rho > 1e-12 ? Eigen::Vector2d(oc.x() / rho, oc.y() / rho)
                                             : Eigen::Vector2d(1.0, 0.0);
  const Eigen::Vector2d centre_mm = rho_c * radial;
  const Eigen::Vector2d px = ProjectPx(c, Eigen::Vector3d(centre_mm.x(), centre_mm.y(), 0.0));
  return {{"centre_px", {px.x(), px.y()}},
          {"semi_major_px", 0.5 * (rho2 - rho1) / pitch},
          {"semi_minor_px", minor_mm / pitch},
          // Image y grows downward, so the radial direction's angle flips sign.
          {"major_angle_rad", std::atan2(-radial.y(), radial.x())}};
}

}  // namespace

Result<Simulation> SimulateSphere(const SceneConfig& config, SimInputs inputs) {
  Simulation sim;
  sim.config = config;
  sim.inputs = std::move(inputs);
  FillStackMetadata(&sim);
  const SceneConfig& c = config;
  double best = 0.0;
  for (size_t j = 0; j < sim.inputs.lamps.lamps.size(); ++j) {
    best = std::max(best, sim.inputs.lamps.intensities[j] *
                              std::max(0.0, sim.inputs.lamps.lamps[j].direction.z()));
  }
  if (!(best > 0.0)) return MakeError(ErrorCode::kInvalidArgument, "no lamp lights the canvas", "rig");
  sim.exposure_e = c.sensor.exposure_fraction * c.sensor.full_well_e / (c.white_reflectance * best);
  const double radius = 0.5 * c.sphere.diameter_mm;
  std::vector<Sphere> spheres;
  for (const Eigen::Vector2d& xy : c.sphere.centres_mm) {
    spheres.push_back({Eigen::Vector3d(xy.x(), xy.y(), radius), radius});  // resting on the card
  }
  const std::array<double, 3> white = WhiteRgb(sim.inputs);
  const bool clean = WantsClean(c);
  const int ss = c.sphere.supersampling;
  const double pitch = c.pixel_pitch_mm;
  json lamps_truth = json::array();
  for (size_t j = 0; j < sim.inputs.lamps.lamps.size(); ++j) {
    const imaging::Lamp& lamp = sim.inputs.lamps.lamps[j];
    const double intensity = sim.inputs.lamps.intensities[j];
    // A disc of radius a at distance r_c giving irradiance 1 at the canvas centre has
    // radiance 1 / (π a²/r_c²); a mirror shows it as π·radiance = r_c²/a² in the units where
    // a white diffuser at normal incidence reads 1.  At infinity: 1 / (π α²) likewise.
    const double alpha = c.sphere.lamp_angular_radius_deg * kPi / 180.0;
    const double radiance =
        lamp.position_mm ? lamp.position_mm->squaredNorm() /
                               (c.sphere.lamp_radius_mm * c.sphere.lamp_radius_mm)
                         : 1.0 / (alpha * alpha);
    SceneView view{c, lamp, spheres, radiance, std::cos(alpha)};
    // Pass 1: every pixel, supersampled n×n near the spheres; remember which pixels saw the
    // lamp.  Pass 2: those pixels and their 8 neighbours again at highlight_supersampling per
    // axis, the samples that see the lamp taken out and put through the lens before the
    // pixel (SplatThroughPsf).  The lamp's image in a ball is a disc about a pixel wide;
    // blurred after pixel integration, or sampled 6×6, its centroid is off by up to 0.06 px,
    // which a position fit amplifies about 40-fold; this way it is within about 0.005 px of
    // the lamp centre's mirror point (calibration_highlight_test.cpp).  The neighbours catch
    // slivers of the lamp that fall between the coarse samples.
    const size_t npx = static_cast<size_t>(c.width) * static_cast<size_t>(c.height);
    std::vector<double> sharp(npx);
    std::vector<uint8_t> saw_lamp(npx, 0);
    auto index = [&](int x, int y) {
      return static_cast<size_t>(y) * static_cast<size_t>(c.width) + static_cast<size_t>(x);
    };
    tbb::parallel_for(0, c.height, [&](int y) {
      for (int x = 0; x < c.width; ++x) {
        const Eigen::Vector3d p = PixelToCanvasMm(x, y, c.width, c.height, pitch);
        bool near_sphere = false;
        for (const Sphere& s : spheres) {
          // A perspective camera sees the silhouette displaced outward by up to about a
          // radius at the canvas plane; widen the supersampled zone accordingly.
          const double margin = 2.0 * pitch + (c.camera_distance_mm > 0.0 ? s.radius : 0.0);
          near_sphere |= std::hypot(p.x() - s.centre.x(), p.y() - s.centre.y()) <
                         s.radius + margin;
        }
        bool lamp_seen = false;
        sharp[index(x, y)] = view.PixelMean(x, y, near_sphere ? ss : 1, &lamp_seen);
        saw_lamp[index(x, y)] = lamp_seen ? 1 : 0;
      }
    });
    const int hs = std::max(ss, c.sphere.highlight_supersampling);
    std::vector<PointSample> lamp_samples;
    std::vector<double> lamp_signal(npx, 0.0);
    for (int y = 0; y < c.height; ++y) {
      for (int x = 0; x < c.width; ++x) {
        bool touches = false;
        for (int dy = -1; dy <= 1 && !touches; ++dy) {
          for (int dx = -1; dx <= 1 && !touches; ++dx) {
            const int xx = x + dx, yy = y + dy;
            touches = xx >= 0 && yy >= 0 && xx < c.width && yy < c.height && saw_lamp[index(xx, yy)];
          }
        }
        if (!touches) continue;
        bool unused = false;
        lamp_samples.clear();
        sharp[index(x, y)] = view.PixelMean(x, y, hs, &unused, &lamp_samples);
        SplatThroughPsf(c.width, c.height, c.sphere.psf_sigma_px, lamp_samples, &lamp_signal);
      }
    }
    std::vector<double> electrons(3 * npx);
    const double k = sim.exposure_e * intensity;
    for (size_t i = 0; i < npx; ++i) {
      for (size_t ch = 0; ch < 3; ++ch) electrons[3 * i + ch] = k * sharp[i] * white[ch];
    }
    BlurPsf(c.width, c.height, c.sphere.psf_sigma_px, &electrons);
    for (size_t i = 0; i < npx; ++i) {
      for (size_t ch = 0; ch < 3; ++ch) electrons[3 * i + ch] += k * lamp_signal[i] * white[ch];
    }
    auto signal = [&](int y, double* e) {
      const size_t row = 3 * static_cast<size_t>(c.width);
      std::copy_n(electrons.begin() + static_cast<long>(row * static_cast<size_t>(y)), row, e);
    };
    imaging::Frame f;
    f.lamp = lamp;
    f.file = sim.frame_names[j] + (c.format == "png" ? ".png" : ".tiff");
    imaging::ImageF clean_frame;
    RenderFrame(sim, Stream::kCalib, static_cast<uint32_t>(j), signal, &f.image,
                clean ? &clean_frame : nullptr);
    sim.stack.frames.push_back(std::move(f));
    if (clean) sim.clean.push_back(std::move(clean_frame));
    // Where each sphere shows the lamp's centre: the mirror point with n ∝ v + l, found by
    // fixed-point iteration (l depends on the point for a near lamp; converges in a few
    // steps since the sphere is small against the lamp distance).
    json highlights = json::array();
    for (const Sphere& s : spheres) {
      Eigen::Vector3d l = lamp.position_mm ? (*lamp.position_mm - s.centre).normalized()
                                           : lamp.direction;
      Eigen::Vector3d x = s.centre;
      for (int it = 0; it < 50; ++it) {
        const Eigen::Vector3d v = c.camera_distance_mm > 0.0
            ? (Eigen::Vector3d(0, 0, c.camera_distance_mm) - x).normalized()
            : Eigen::Vector3d(0, 0, 1);
        x = s.centre + s.radius * (v + l).normalized();
        if (lamp.position_mm) l = (*lamp.position_mm - x).normalized();
      }
      const Eigen::Vector2d px = ProjectPx(c, x);
      highlights.push_back({{"point_mm", {x.x(), x.y(), x.z()}},
                            {"pixel", {px.x(), px.y()}},
                            {"light_direction", {l.x(), l.y(), l.z()}}});
    }
    lamps_truth.push_back({{"name", lamp.name}, {"highlights", highlights}});
  }
  RenderWhiteAndDark(&sim);
  imaging::ImageU16 dark;
  imaging::ImageF clean_dark;
  RenderFrame(sim, Stream::kDark, 0, [&](int, double* e) { std::fill(e, e + 3 * c.width, 0.0); },
              &dark, clean ? &clean_dark : nullptr);
  sim.stack.dark = std::move(dark);
  if (clean) sim.clean_dark = std::move(clean_dark);
  json spheres_truth = json::array();
  for (const Sphere& s : spheres) {
    spheres_truth.push_back(
        {{"centre_mm", {s.centre.x(), s.centre.y(), s.centre.z()}},
         {"radius_mm", s.radius},
         {"centre_pixel", {ProjectPx(c, s.centre).x(), ProjectPx(c, s.centre).y()}},
         {"radius_px", s.radius / pitch},
         {"outline", OutlineTruth(c, s)}});
  }
  json t;
  t["scene"] = "sphere";
  t["spheres"] = spheres_truth;
  t["lamps"] = lamps_truth;
  t["mirror_reflectance"] = c.sphere.mirror_reflectance;
  t["background_reflectance"] = c.sphere.background_reflectance;
  t["lamp_radius_mm"] = c.sphere.lamp_radius_mm;
  t["note"] = "pixel coordinates are 0-based with pixel centres at integers, x right, y down";
  sim.scene_truth_json = t.dump(2);
  return sim;
}

}  // namespace impasto::sim
