// Test-only helpers for the estimator tests (header-only, not in the library): a small
// renderer of Lambertian + Torrance-Sparrow stacks from known normals, written from the
// model of METHOD.md eq. (10) through render/reflection.h, and error measures.
#pragma once

#include <algorithm>
#include <cmath>
#include <functional>
#include <random>
#include <vector>

#include <Eigen/Core>

#include "estimator/estimator.h"
#include "estimator/photometric.h"
#include "imaging/stack.h"
#include "render/reflection.h"

namespace impasto::estimator::testing_util {

// The booth's default rig (METHOD.md §2): TOP plus 8 azimuths at `incidence_deg`.
inline std::vector<Eigen::Vector3d> BoothLights(double incidence_deg = 45.0) {
  std::vector<Eigen::Vector3d> l{{0.0, 0.0, 1.0}};
  const double t = incidence_deg * M_PI / 180.0;
  for (int k = 0; k < 8; ++k) {
    const double a = k * M_PI / 4.0;
    l.emplace_back(std::sin(t) * std::cos(a), std::sin(t) * std::sin(a), std::cos(t));
  }
  return l;
}

struct SynthOptions {
  int width = 32;
  int height = 32;
  std::vector<Eigen::Vector3d> lights = BoothLights();
  Eigen::Vector3d albedo{0.6, 0.5, 0.4};  // camera-RGB reflectance (white units)
  double exposure_codes = 40000.0;        // code value of a white at normal incidence
  double black_level = 0.0;
  double white_reflectance = 0.99;
  double beta = 0.0;                      // Torrance-Sparrow strength (0 = Lambertian)
  double gamma_rad = 0.07;
  double refractive_index = 1.45;
  bool near = false;                      // lamps as point sources at lamp_distance_mm
  double lamp_distance_mm = 300.0;
  double pixel_pitch_mm = 1.0;
  double read_noise_codes = 0.0;
  double white_level = 65535.0;
  bool with_white = true;
  unsigned seed = 1;
  // Normal at pixel (x, y); default: a spherical cap tilting up to ~40° at the corners.
  std::function<Eigen::Vector3d(int, int)> normal;
  // Optional per-pixel albedo override.
  std::function<Eigen::Vector3d(int, int)> albedo_at;
};

inline Eigen::Vector3d CapNormal(int x, int y, int w, int h) {
  const double u = (x + 0.5 - 0.5 * w) / (0.5 * w) * 0.45;
  const double v = -(y + 0.5 - 0.5 * h) / (0.5 * h) * 0.45;
  return Eigen::Vector3d(u, v, std::sqrt(std::max(0.0, 1.0 - u * u - v * v))).normalized();
}

inline uint16_t Quantise(double v, double white_level) {
  return static_cast<uint16_t>(std::clamp(std::round(v), 0.0, white_level));
}

// Renders frames (and white board, no dark) with eq. (10) in camera RGB.
inline imaging::Stack RenderStack(const SynthOptions& o, imaging::ImageF* truth_normals = nullptr) {
  imaging::Stack s;
  s.source = "synthetic";
  s.format = "sim";
  s.black_level = o.black_level;
  s.white_level = o.white_level;
  s.white_reflectance = o.white_reflectance;
  s.pixel_pitch_mm = o.near ? o.pixel_pitch_mm : 0.0;
  std::mt19937 rng(o.seed);
  std::normal_distribution<double> noise(0.0, 1.0);
  if (truth_normals) *truth_normals = imaging::ImageF(o.width, o.height, 3);
  const Eigen::Vector3d v(0.0, 0.0, 1.0);
  for (const auto& dir : o.lights) {
    imaging::Frame f;
    f.lamp.direction = dir.normalized();
    const Eigen::Vector3d pos = f.lamp.direction * o.lamp_distance_mm;
    if (o.near) f.lamp.position_mm = pos;
    f.image = imaging::ImageU16(o.width, o.height, 3);
    imaging::ImageU16 white(o.width, o.height, 3);
    for (int y = 0; y < o.height; ++y) {
      for (int x = 0; x < o.width; ++x) {
        const Eigen::Vector3d n = o.normal ? o.normal(x, y).normalized() : CapNormal(x, y, o.width, o.height);
        if (truth_normals) for (int c = 0; c < 3; ++c) truth_normals->at(x, y, c) = static_cast<float>(n(c));
        Eigen::Vector3d l = f.lamp.direction;
        double falloff = 1.0;
        if (o.near) {
          const Eigen::Vector3d p((x + 0.5 - 0.5 * o.width) * o.pixel_pitch_mm,
                                  (0.5 * o.height - y - 0.5) * o.pixel_pitch_mm, 0.0);
          l = (pos - p).normalized();
          falloff = pos.squaredNorm() / (pos - p).squaredNorm();
        }
        const render::TsGeometry g = render::ComputeTsGeometry(n, l, v);
        const double spec = render::TsSpecularFactor(g, o.gamma_rad, o.beta, o.refractive_index);
        const Eigen::Vector3d a = o.albedo_at ? o.albedo_at(x, y) : o.albedo;
        for (int c = 0; c < 3; ++c) {
          const double signal = o.exposure_codes * falloff * (render::LambertFactor(g) * a(c) + spec);
          f.image.at(x, y, c) = Quantise(o.black_level + signal + o.read_noise_codes * noise(rng), o.white_level);
          const double wsig = o.exposure_codes * falloff * o.white_reflectance * std::max(0.0, l.z());
          white.at(x, y, c) = Quantise(o.black_level + wsig + o.read_noise_codes * noise(rng), o.white_level);
        }
      }
    }
    s.frames.push_back(std::move(f));
    if (o.with_white) s.white.push_back(std::move(white));
  }
  return s;
}

// The photometric pass alone (identity reflectance step: σ = ρ′), for tests that need no
// spectral data.
struct PassRun {
  archive::Archive archive;
  Quality quality;
  imaging::ImageF rho;
  PassCounts counts;
};

inline Result<PassRun> RunPass(const imaging::Stack& stack, const EstimatorOptions& options) {
  IMPASTO_ASSIGN_OR_RETURN(FlatFieldSetup setup, FlatFieldSetup::Create(stack, options));
  PassRun r;
  const int w = setup.width, h = setup.height;
  r.archive.normal_x = imaging::ImageF(w, h, 1);
  r.archive.normal_y = imaging::ImageF(w, h, 1);
  for (auto& c : r.archive.coefficients) c = imaging::ImageF(w, h, 1);
  r.archive.confidence = imaging::ImageF(w, h, 1);
  r.quality.kept_count = imaging::Image<uint8_t>(w, h, 1);
  r.quality.sqrt_cond = imaging::ImageF(w, h, 1);
  r.quality.flags = imaging::Image<uint8_t>(w, h, 1);
  r.rho = imaging::ImageF(w, h, 3);
  PassOutputs out;
  out.archive = &r.archive;
  out.quality = &r.quality;
  out.rho_prime = &r.rho;
  ReflectanceStep refl;
  IMPASTO_ASSIGN_OR_RETURN(r.counts, RunPhotometricPass(setup, ResolveSelection(options), refl, options.threads, out));
  return r;
}

inline double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)) * 180.0 / M_PI;
}

struct AngularStats {
  double mean_deg = 0.0;
  double max_deg = 0.0;
  int valid = 0;
  int invalid = 0;
};

inline AngularStats CompareNormals(const archive::Archive& a, const imaging::ImageF& truth) {
  AngularStats st;
  double sum = 0.0;
  for (int y = 0; y < a.height(); ++y) {
    for (int x = 0; x < a.width(); ++x) {
      if (a.confidence.at(x, y) <= 0.0f) {
        ++st.invalid;
        continue;
      }
      const double nx = a.normal_x.at(x, y), ny = a.normal_y.at(x, y);
      const Eigen::Vector3d n(nx, ny, std::sqrt(std::max(0.0, 1.0 - nx * nx - ny * ny)));
      const Eigen::Vector3d t(truth.at(x, y, 0), truth.at(x, y, 1), truth.at(x, y, 2));
      const double e = AngleDeg(n, t);
      sum += e;
      st.max_deg = std::max(st.max_deg, e);
      ++st.valid;
    }
  }
  st.mean_deg = st.valid > 0 ? sum / st.valid : 0.0;
  return st;
}

inline bool AllFinite(const archive::Archive& a) {
  auto finite = [](const imaging::ImageF& im) {
    for (float v : im.samples()) if (!std::isfinite(v)) return false;
    return true;
  };
  bool ok = finite(a.normal_x) && finite(a.normal_y) && finite(a.confidence);
  for (const auto& c : a.coefficients) ok = ok && finite(c);
  return ok;
}

}  // namespace impasto::estimator::testing_util
