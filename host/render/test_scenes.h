// Test helpers: synthetic archives and smooth reflectance bases (tests only).
#pragma once

#include <cmath>
#include <functional>
#include <random>

#include "archive/archive.h"
#include "spectral/grid.h"
#include "spectral/spectrum.h"

namespace impasto::render::testing {

// A smooth, positive first component and two signed ones, like a PCA basis without mean
// removal (METHOD.md §4, the paper's Fig. 11).
inline std::array<spectral::Spectrum, 3> SmoothBasis() {
  std::array<spectral::Spectrum, 3> b;
  for (int i = 0; i < spectral::kNumSamples; ++i) {
    const double t = (spectral::kCanonicalGrid.WavelengthNm(i) - 550.0) / 150.0;  // −1..1
    b[0][i] = 0.5 + 0.1 * t;
    b[1][i] = 0.4 * t;
    b[2][i] = 0.3 * (1.5 * t * t - 0.5);
  }
  return b;
}

struct Texel {
  double nx = 0, ny = 0;
  std::array<double, 3> sigma{1, 0, 0};
  double confidence = 1.0;
};

inline archive::Archive MakeArchive(int w, int h, double width_mm, double height_mm,
                                    const std::function<Texel(int, int)>& texel) {
  archive::Archive a;
  a.normal_x = imaging::ImageF(w, h, 1);
  a.normal_y = imaging::ImageF(w, h, 1);
  for (auto& c : a.coefficients) c = imaging::ImageF(w, h, 1);
  a.confidence = imaging::ImageF(w, h, 1);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const Texel t = texel(x, y);
      a.normal_x.at(x, y) = static_cast<float>(t.nx);
      a.normal_y.at(x, y) = static_cast<float>(t.ny);
      for (int k = 0; k < 3; ++k) a.coefficients[k].at(x, y) = static_cast<float>(t.sigma[k]);
      a.confidence.at(x, y) = static_cast<float>(t.confidence);
    }
  }
  a.basis = SmoothBasis();
  a.canvas_width_mm = width_mm;
  a.canvas_height_mm = height_mm;
  return a;
}

// A random painting: normals tilted up to `max_tilt_rad`, coefficients giving reflectances
// roughly in [0.05, 0.9] with the smooth basis.
inline archive::Archive RandomArchive(int w, int h, std::mt19937_64& rng, double max_tilt_rad) {
  std::uniform_real_distribution<double> tilt(0.0, max_tilt_rad), az(0.0, 2 * M_PI);
  std::uniform_real_distribution<double> s0(0.2, 1.6), s12(-0.5, 0.5);
  return MakeArchive(w, h, w * 0.5, h * 0.5, [&](int, int) {
    Texel t;
    const double th = tilt(rng), ph = az(rng);
    t.nx = std::sin(th) * std::cos(ph);
    t.ny = std::sin(th) * std::sin(ph);
    t.sigma = {s0(rng), s12(rng) * 0.6, s12(rng) * 0.6};
    return t;
  });
}

}  // namespace impasto::render::testing
