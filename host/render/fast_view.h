// The fast path's row kernel for a pinhole view under distant lamps (METHOD.md §6, eq. 10
// through the per-lamp operators of response.h): the view vector v, and with it the
// bisector q = (l + v)/|l + v|, θ_q and F(θ_q, n), change from pixel to pixel, so they are
// computed per pixel — in structure-of-arrays loops that vectorise (fast_simd.h), as the
// orthographic kernel (fast_ortho.h) does with them hoisted.  Rays are Camera::Generate's
// (their directions interpolated along the row, to rounding); the hit is Canvas::Intersect's
// plane z = 0 written out per pixel (same point, u and v to rounding, 1e-16: a float tap
// weight moves with probability ~1e-9 per pixel), the taps
// Canvas::TapsU/TapsV's arithmetic and the gather Canvas::Sample's, so both paths see the
// same surface.
#pragma once

#include <array>
#include <vector>

#include "render/fast_ortho.h"
#include "render/view.h"

namespace impasto::render::fast {

struct ViewLamp {
  double lx = 0, ly = 0, lz = 1;  // toward the lamp
  double intensity = 1.0;
  std::array<double, 9> diffuse{};   // P · M_j, row-major
  std::array<double, 3> specular{};  // P · e_j
};

struct ViewShading {
  std::vector<ViewLamp> lamps;
  std::array<double, 9> ambient{};  // P · a M_A, zero without ambient light
  double ln2_over_gamma2 = 0.0;     // ln 2 / γ² (eq. 11)
  double beta = 0.0;                // β of eq. (10); 0 without a lobe
  double refractive_index = 1.45;   // n of eq. (12)
};

struct ViewRow {
  explicit ViewRow(int width);
  OrthoRow surface;  // the gathered surface and the output sums
  PixelTaps taps;
  std::vector<double> vx, vy, vz;  // toward the viewer, unit
};

// Rays of row y, their hits, taps and view vectors, then the gather.
void PrepareViewRow(const Canvas& canvas, const Camera& camera, int y, ViewRow* row);

// o = P [a (1 + n_z)/2 M_A σ + Σ_j I_j (cos θ_l M_j σ + s_j e_j)] where n·v > 0, else 0
// (the texel's back faces the viewer, §6); s_j = β D F G / cos θ_v of eq. (10), 0 where
// n·l ≤ 0.
void ShadeViewRow(const ViewShading& shading, ViewRow* row);

}  // namespace impasto::render::fast
