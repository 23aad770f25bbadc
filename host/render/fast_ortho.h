// The orthographic row kernel of the fast path (METHOD.md §6, eq. 10 through the per-lamp
// operators of response.h), structure of arrays and branch-free so the per-lamp loop
// vectorises (fast_simd.h picks AVX-512, AVX2 or baseline at run time).
//
// An orthographic ray's canvas point depends on the column alone for u and on the row alone
// for v, so the hit test and the bilinear taps are computed once per column and once per row
// (render.cpp, with the Intersect and Canvas::Taps the general path uses) and a row is shaded
// in passes: gather the texels into float arrays (Canvas::Sample's float operations in the
// same order, so both paths see the same surface), then per tile of kTile pixels — small
// enough that the tile's arrays stay in L1 across lamps — evaluate eq. (10) a lamp at a time
// with every lamp constant hoisted: v = (0, 0, 1), and for a distant lamp l, q, θ_q and
// F(θ_q, n) are fixed.  The output-space matrix (colour_out.h) is folded into each lamp's
// operators, so the sums come out in the frame's colour space.
#pragma once

#include <array>
#include <vector>

#include "render/scene.h"

namespace impasto::render::fast {

// One distant lamp: everything the per-pixel loop needs, in plain doubles.
struct OrthoLamp {
  double lx = 0, ly = 0, lz = 1;  // toward the lamp
  double qx = 0, qy = 0, qz = 1;  // bisector of l and v = (0, 0, 1)
  double intensity = 1.0;         // I_j
  double beta_fresnel = 0.0;      // β F(θ_q, n); 0 without a lobe (or θ_q at grazing)
  double two_over_cos_q = 0.0;    // 2 / cos θ_q of eq. (13)
  std::array<double, 9> diffuse{};  // P · M_j, row-major (P the output matrix)
  std::array<double, 3> specular{};  // P · e_j
};

struct OrthoShading {
  std::vector<OrthoLamp> lamps;
  std::array<double, 9> ambient{};  // P · a M_A, zero without ambient light
  double ln2_over_gamma2 = 0.0;     // ln 2 / γ² of eq. (11); 0 without a lobe
};

struct ColumnTap {
  Canvas::AxisTaps taps;
  bool hit = false;
};

// Pixels per shading tile: 512 × (7 floats + 4 doubles) = 30 KB, inside a 48 KB L1d.
inline constexpr int kTile = 512;

// Scratch of one row, structure of arrays: the gathered surface (float, as the canvas holds
// it) and the running sums in the output space (double).
struct OrthoRow {
  explicit OrthoRow(int width);
  int width;
  std::vector<float> nx, ny, nz, s0, s1, s2, seen;
  std::vector<double> o0, o1, o2;
};

// Canvas::Sample for every pixel of the row whose v taps are `ty`.  seen = 1 where a valid
// texel contributes and the normal faces the viewer (N.Z > 0), else 0 with N = (0, 0, 1) and
// σ = 0, so the shading below stays finite and exactly 0 there.
void GatherRow(const Canvas& canvas, const Canvas::AxisTaps& ty, const ColumnTap* cols,
               OrthoRow* row);

// Bilinear taps of every pixel of a row in both axes (Canvas::TapsU/TapsV of its hit), for
// views where u and v both vary along a row; hit = 0 for a ray that misses the canvas.
// Structure of arrays, so the loop that computes them vectorises.
struct PixelTaps {
  explicit PixelTaps(int width)
      : x0(width), x1(width), y0(width), y1(width), ax(width), ay(width), hit(width) {}
  std::vector<int> x0, x1, y0, y1;
  std::vector<float> ax, ay, hit;
};

// GatherRow with per-pixel taps, and without the orthographic back-face test: the caller
// tests n·v per pixel (fast_view.h).
void GatherPixels(const Canvas& canvas, const PixelTaps& taps, OrthoRow* row);

// o = P [a (1 + n_z)/2 M_A σ + Σ_j I_j (cos θ_l M_j σ + s_j e_j)] over the whole row, with s_j
// the specular factor of eq. (10) and 0 for self-shadowed lamps (n·l ≤ 0, §6).
void ShadeRow(const OrthoShading& shading, OrthoRow* row);

}  // namespace impasto::render::fast
