#include "render/fast_ortho.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "render/fast_simd.h"

// The gathers of the vector kernels (orthographic rows: GatherRow; per-pixel taps for the
// pinhole kernel: GatherPixels), compiled with -ffp-contract=off (CMakeLists.txt): their
// float arithmetic must round exactly as Canvas::Sample's does in the baseline build,
// whichever clone runs, or the lobe would see a different normal (fast_ortho.h).
namespace impasto::render::fast {

namespace {

// One texel as eight floats (nx, ny, nz, σ0, σ1, σ2, valid, pad) in a GCC vector: the
// bilinear blend below is then 4 multiplies and 3 adds for all channels at once (two SSE
// halves on baseline x86-64, one AVX register in the wider clones).
typedef float Texel8 __attribute__((vector_size(32)));
// Through a pointer, not by value: a 32-byte vector return changes the baseline ABI.
IMPASTO_CLONE_INLINE void LoadTexel(const float* p, Texel8* t) { std::memcpy(t, p, sizeof *t); }

// One pixel of pass 1: the four taps blended with Canvas::Sample's float operations in its
// order (weights times validity, a left-to-right sum over the taps), all eight channels at
// once.  Lane 6 then holds Σ w_k · valid_k = w00 + w10 + w01 + w11, Sample's wsum to the
// bit (valid is exactly 0 or 1, and w · 1 = w).  A column that misses the canvas has taps
// (0, 0), valid loads, and its result zeroed by `hit` = 0 (1 · q = q exactly otherwise).
IMPASTO_CLONE_INLINE void BlendPixel(const float* row0, const float* row1, float ay,
                                     const ColumnTap& c, Texel8* q) {
  constexpr int kF = Canvas::kTexelFloats;
  const float ax = c.taps.frac;
  Texel8 t00, t10, t01, t11;
  LoadTexel(row0 + c.taps.i0 * kF, &t00);
  LoadTexel(row0 + c.taps.i1 * kF, &t10);
  LoadTexel(row1 + c.taps.i0 * kF, &t01);
  LoadTexel(row1 + c.taps.i1 * kF, &t11);
  const float w00 = (1 - ax) * (1 - ay) * t00[6], w10 = ax * (1 - ay) * t10[6];
  const float w01 = (1 - ax) * ay * t01[6], w11 = ax * ay * t11[6];
  const float hit = c.hit ? 1.0f : 0.0f;
  *q = (w00 * t00 + w10 * t10 + w01 * t01 + w11 * t11) * hit;
}

// Pass 1 of the gather: eight pixels at a time blended, their 8 × 8 block transposed with
// shuffles (the usual unpack / 64-bit shuffle / 128-bit lane exchange) so each channel is
// one vector store into the row's arrays (σ into s0..s2, the normal's sum into nx..nz, wsum
// into seen), then the remainder one pixel at a time.
IMPASTO_CLONE_INLINE void BlendTaps(const float* row0, const float* row1, float ay,
                                    const ColumnTap* cols, int n, OrthoRow* r, int x0) {
  typedef int Lanes8 __attribute__((vector_size(32)));
  float* out[7] = {&r->nx[x0], &r->ny[x0], &r->nz[x0], &r->s0[x0],
                   &r->s1[x0], &r->s2[x0], &r->seen[x0]};
  int x = 0;
  for (; x + 8 <= n; x += 8) {
    Texel8 q[8];
    for (int k = 0; k < 8; ++k) BlendPixel(row0, row1, ay, cols[x + k], &q[k]);
    Texel8 t[8], u[8];
    for (int k = 0; k < 4; ++k) {
      t[2 * k] = __builtin_shuffle(q[2 * k], q[2 * k + 1], Lanes8{0, 8, 1, 9, 4, 12, 5, 13});
      t[2 * k + 1] =
          __builtin_shuffle(q[2 * k], q[2 * k + 1], Lanes8{2, 10, 3, 11, 6, 14, 7, 15});
    }
    for (int h = 0; h < 2; ++h) {  // pixels 0–3, then 4–7
      const int b = 4 * h;
      u[b + 0] = __builtin_shuffle(t[b], t[b + 2], Lanes8{0, 1, 8, 9, 4, 5, 12, 13});
      u[b + 1] = __builtin_shuffle(t[b], t[b + 2], Lanes8{2, 3, 10, 11, 6, 7, 14, 15});
      u[b + 2] = __builtin_shuffle(t[b + 1], t[b + 3], Lanes8{0, 1, 8, 9, 4, 5, 12, 13});
      u[b + 3] = __builtin_shuffle(t[b + 1], t[b + 3], Lanes8{2, 3, 10, 11, 6, 7, 14, 15});
    }
    for (int k = 0; k < 4; ++k) {  // channel k from u[k] (low lanes) and u[k + 4]
      const Texel8 lo = __builtin_shuffle(u[k], u[k + 4], Lanes8{0, 1, 2, 3, 8, 9, 10, 11});
      const Texel8 hi = __builtin_shuffle(u[k], u[k + 4], Lanes8{4, 5, 6, 7, 12, 13, 14, 15});
      std::memcpy(out[k] + x, &lo, sizeof lo);
      if (k + 4 < 7) std::memcpy(out[k + 4] + x, &hi, sizeof hi);
    }
  }
  for (; x < n; ++x) {
    Texel8 q;
    BlendPixel(row0, row1, ay, cols[x], &q);
    for (int k = 0; k < 7; ++k) out[k][x] = q[k];
  }
}

// Pass 2, across pixels (so the square root and the divisions run 8 or 16 wide): Sample's
// normalisation and rejections — no valid texel, cancelling normals — and the texel's back
// facing the viewer (N.Z ≤ 0, orthographic view only: `front_only`), black (§6).  In place:
// wsum in `seen` becomes the 0/1 flag.
IMPASTO_CLONE_INLINE void NormaliseTaps(int n, bool front_only, float* __restrict nx,
                                        float* __restrict ny, float* __restrict nz,
                                        float* __restrict s0, float* __restrict s1,
                                        float* __restrict s2, float* __restrict seen) {
  for (int x = 0; x < n; ++x) {
    const float wsum = seen[x];
    const float q0 = nx[x], q1 = ny[x], q2 = nz[x];
    // Eigen's Vector3f::norm() sums as c0 + (c1 + c2) (its unrolled reduction halves the
    // range), and Canvas::Sample uses it: the same association gives the same float normal.
    // It matters: one ulp of |n| moves n·q by 6e-8, and near the lobe's peak D by
    // 2 ln2 · 6e-8 / γ² = 2.3e-5 at γ = 0.06.
    const float len = std::sqrt(q0 * q0 + (q1 * q1 + q2 * q2));
    const float inv = 1.0f / wsum;
    const float z = q2 / len;
    const bool ok = (wsum > 1e-6f) & (len > 1e-6f * wsum) & (!front_only | (z > 0.0f));
    nx[x] = ok ? q0 / len : 0.0f;
    ny[x] = ok ? q1 / len : 0.0f;
    nz[x] = ok ? z : 1.0f;
    s0[x] = ok ? s0[x] * inv : 0.0f;
    s1[x] = ok ? s1[x] * inv : 0.0f;
    s2[x] = ok ? s2[x] * inv : 0.0f;
    seen[x] = ok ? 1.0f : 0.0f;
  }
}

}  // namespace

IMPASTO_WIDE_LOOPS
void GatherRow(const Canvas& canvas, const Canvas::AxisTaps& ty, const ColumnTap* cols,
               OrthoRow* r) {
  const float* row0 = canvas.texel(0, ty.i0);
  const float* row1 = canvas.texel(0, ty.i1);
  for (int x0 = 0; x0 < r->width; x0 += kTile) {  // a tile's arrays stay in L1 for pass 2
    const int n = std::min(kTile, r->width - x0);
    BlendTaps(row0, row1, ty.frac, cols + x0, n, r, x0);
    NormaliseTaps(n, true, &r->nx[x0], &r->ny[x0], &r->nz[x0], &r->s0[x0], &r->s1[x0],
                  &r->s2[x0], &r->seen[x0]);
  }
}

IMPASTO_WIDE_LOOPS
void GatherPixels(const Canvas& canvas, const PixelTaps& taps, OrthoRow* r) {
  constexpr int kF = Canvas::kTexelFloats;
  for (int x0 = 0; x0 < r->width; x0 += kTile) {
    const int n = std::min(kTile, r->width - x0);
    // Pass 1 as BlendTaps, with both axes' taps per pixel.
    for (int x = x0; x < x0 + n; ++x) {
      const float ax = taps.ax[x], ay = taps.ay[x];
      Texel8 t00, t10, t01, t11;
      LoadTexel(canvas.texel(taps.x0[x], taps.y0[x]), &t00);
      LoadTexel(canvas.texel(taps.x1[x], taps.y0[x]), &t10);
      LoadTexel(canvas.texel(taps.x0[x], taps.y1[x]), &t01);
      LoadTexel(canvas.texel(taps.x1[x], taps.y1[x]), &t11);
      const float w00 = (1 - ax) * (1 - ay) * t00[6], w10 = ax * (1 - ay) * t10[6];
      const float w01 = (1 - ax) * ay * t01[6], w11 = ax * ay * t11[6];
      const Texel8 q = w00 * t00 + w10 * t10 + w01 * t01 + w11 * t11;
      r->nx[x] = q[0];
      r->ny[x] = q[1];
      r->nz[x] = q[2];
      r->s0[x] = q[3];
      r->s1[x] = q[4];
      r->s2[x] = q[5];
      r->seen[x] = taps.hit[x] * q[6];
    }
    static_assert(kF == 8);
    NormaliseTaps(n, false, &r->nx[x0], &r->ny[x0], &r->nz[x0], &r->s0[x0], &r->s1[x0],
                  &r->s2[x0], &r->seen[x0]);
  }
}

}  // namespace impasto::render::fast
