// The clean-pixel fast path (see fast_pass.h).  Equation numbers are METHOD.md's.
//
// Each phase is a plain loop over the pixels of a block with the lights in an outer loop, so
// GCC vectorises it across pixels.  RunFastBlock is compiled three times (target_clones) and
// the loader picks AVX-512, AVX2 or the portable SSE2 build for the CPU it runs on: the
// binaries stay portable (no -march).  Neither clone contracts a·b + c into an FMA (the
// project compiles ISO C++, -ffp-contract=off), and every expression keeps the operand order
// of SolvePixel/SolveReflectance (Eigen's 3-term dot is x0 + (x1 + x2), its Matrix3f·Vector3f
// likewise), so a clean pixel gets the bits the scalar path would give it.
#include "estimator/fast_pass.h"

#include <algorithm>
#include <cfloat>
#include <cmath>

namespace impasto::estimator {

void PrepareFastPathTile(const FlatFieldSetup& s, const SelectionParams& p, const ReflectanceStep& refl,
                         const TileConstants& tc, SubsetSolver& solver, FastPathTile& t) {
  t.enabled = false;
  const int n = s.lights;
  if (!p.fast_path || p.selection != Selection::kRobust || p.apply_w1 || p.paper_average ||
      s.channels != 3 || n < 3 || n > kFastMaxLights || !solver.cached()) {
    return;
  }
  // Near lamps with narrow geometry tiles (2 px on the simulated booth at 1 m with the old
  // 0.02° bound; 24 px with the 0.2° default) give blocks of a few pixels: the per-block set-up
  // then costs more than it saves (measured at 2 px: RunFastBlock 8 % of that pass for 0.16 %
  // of its pixels finished), so tiles under 16 px stay scalar.
  if (s.near_lights && s.tile_px < 16) return;
  uint8_t all[kFastMaxLights];
  for (int j = 0; j < n; ++j) all[j] = 1;
  const uint32_t full = (1u << n) - 1u;
  const SubsetSolve& sol = solver.Get(full, all);
  // SolvePixel's re-admission loop stops at once only when the full set is solvable and
  // within the √cond bound; otherwise every pixel takes the scalar path.
  if (!sol.solvable || (p.enforce_min_kept && !(sol.sqrt_cond <= p.max_sqrt_cond))) return;
  t.lights = n;
  for (int j = 0; j < n; ++j) {
    const auto ju = static_cast<size_t>(j);
    for (int r = 0; r < 3; ++r) t.pinv[r][j] = sol.pinv[static_cast<size_t>(r * n + j)];
    const Eigen::Vector3f& l = tc.directions[ju];
    t.lx[j] = l.x();
    t.ly[j] = l.y();
    t.lz[j] = l.z();
    t.one_minus_hat[j] = 1.0f - sol.hat[ju];
    t.loo_ok[j] = t.one_minus_hat[j] >= kMinOneMinusHat ? 1 : 0;
    const Eigen::Vector3f q(l.x(), l.y(), l.z() + 1.0f);  // as SolvePixel's cone step
    t.qx[j] = q.x();
    t.qy[j] = q.y();
    t.qz[j] = q.z();
    t.qn[j] = q.norm();
    t.cone_ok[j] = t.loo_ok[j] && t.qn[j] > 1e-6f ? 1 : 0;
    for (int c = 0; c < 3; ++c) t.k[j][c] = tc.k[j][c];
  }
  t.reported_sqrt_cond = std::min(sol.sqrt_cond, kMaxReportedSqrtCond);
  // Confidence() = clamp(c_count · c_cond · c_fit): the first product is fixed for all lights.
  t.conf_count_cond = std::clamp((static_cast<float>(n) - 2.0f) / 3.0f, 0.0f, 1.0f) *
                      std::min(1.0f, 3.0f / std::max(t.reported_sqrt_cond, 1e-6f));
  const int floor_count = p.enforce_min_kept ? std::max(3, std::min(p.min_kept, n)) : 3;
  t.cone = p.specular_cone_drops > 0 && p.specular_cone_cos < 1.0f;
  t.residual = p.residual_rejection && p.max_rejections > 0 && n > floor_count;
  t.luminance = p.use_luminance;
  t.cone_cos = p.specular_cone_cos;
  t.w2 = p.w2;
  t.highlight_fraction = p.highlight_fraction;
  t.outlier_fraction = p.outlier_fraction;
  t.min_cos = p.min_cos_reflectance;
  t.white = !s.whites.empty();
  t.black = s.black_level;
  t.saturation = s.saturation_code;
  t.floor_codes = s.noise_floor_codes;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) t.solve[r][c] = refl.solve(r, c);
    t.row_max[r] = refl.check_row_max[r];
    t.row_min[r] = refl.check_row_min[r];
  }
  t.bound_lo = refl.check_lo + kBoundCheckMargin;
  t.bound_hi = refl.check_hi - kBoundCheckMargin;
  t.check_rows = refl.check_rows.empty() ? nullptr : refl.check_rows.data();
  t.check_count = static_cast<int>(refl.check_rows.size());
  t.has_bounded_solve = refl.bounded != nullptr;
  t.enabled = true;
}

namespace {

// Eqs (3), (6): dark subtraction and flat-field of light j for the block, and the sample
// tests of LoadSamples/SolvePixel that send a pixel to the scalar path (clipped frame or
// board, board in the noise, (I − D) in the noise floor).
template <bool kWhite, bool kLuminance>
inline void LoadLight(const FastPathTile& t, const uint16_t* __restrict fp, const uint16_t* __restrict wp,
                      const float (&d)[3][kFastBlock], int j, int count, FastBlock& o,
                      int32_t* __restrict reject) {
  const float k0 = t.k[j][0], k1 = t.k[j][1], k2 = t.k[j][2];
  const float sat = t.saturation, floor_codes = t.floor_codes;
  float* __restrict f0 = o.f[j][0];
  float* __restrict f1 = o.f[j][1];
  float* __restrict f2 = o.f[j][2];
  float* __restrict mean = o.mean[j];
  float* __restrict g = o.g[j];
  for (int i = 0; i < count; ++i) {
    const float r0 = fp[3 * i], r1 = fp[3 * i + 1], r2 = fp[3 * i + 2];
    const float n0 = r0 - d[0][i], n1 = r1 - d[1][i], n2 = r2 - d[2][i];
    int32_t bad = (r0 >= sat) | (r1 >= sat) | (r2 >= sat);
    float v0, v1, v2;
    if constexpr (kWhite) {
      const float w0 = wp[3 * i], w1 = wp[3 * i + 1], w2 = wp[3 * i + 2];
      const float e0 = w0 - d[0][i], e1 = w1 - d[1][i], e2 = w2 - d[2][i];
      bad |= (w0 >= sat) | (e0 <= floor_codes) | (e0 <= 0.0f) | (w1 >= sat) | (e1 <= floor_codes) | (e1 <= 0.0f) |
             (w2 >= sat) | (e2 <= floor_codes) | (e2 <= 0.0f);
      v0 = n0 * k0 / e0;
      v1 = n1 * k1 / e1;
      v2 = n2 * k2 / e2;
    } else {
      v0 = n0 * k0;
      v1 = n1 * k1;
      v2 = n2 * k2;
    }
    const float m = (v0 + v1 + v2) * (1.0f / 3.0f);
    const float signal = kLuminance ? (n0 + n1 + n2) * (1.0f / 3.0f) : n1;
    bad |= signal < floor_codes;
    f0[i] = v0;
    f1[i] = v1;
    f2[i] = v2;
    mean[i] = m;
    g[i] = kLuminance ? m : v1;
    reject[i] |= bad;
  }
}

// SolvePixel's two tests on the first fit for light j, as selects (no branch: vectorised).
template <bool kCone, bool kResidual>
inline void RejectionTests(const float* __restrict g, const float* __restrict b0, const float* __restrict b1,
                           const float* __restrict b2, const float* __restrict alb,
                           const float* __restrict cone_min, const float* __restrict inv_hi,
                           const float* __restrict inv_lo, float lx, float ly, float lz, float omh, float qx,
                           float qy, float qz, float qn, float ccos, int count, int32_t* __restrict reject) {
  for (int i = 0; i < count; ++i) {
    const float pred = b0[i] * lx + b1[i] * ly + b2[i] * lz;
    const float loo = (g[i] - pred) / omh;
    int32_t r = 0;
    if constexpr (kCone) {
      const float c = (b0[i] * qx + b1[i] * qy + b2[i] * qz) / (alb[i] * qn);
      r |= (loo > cone_min[i]) & (c > ccos);
    }
    if constexpr (kResidual) {
      // score = loo > 0 ? loo·inv_hi : −loo·inv_lo, and score > 1, written as two selects:
      // GCC turns the compare of a selected value into a branch, which stops vectorisation.
      const float score_hi = loo * inv_hi[i], score_lo = -loo * inv_lo[i];
      const bool brighter = loo > 0.0f;
      r |= (pred <= 0.0f) | (brighter & (score_hi > 1.0f)) | (!brighter & (score_lo > 1.0f));
    }
    reject[i] |= r;
  }
}

}  // namespace

#ifndef IMPASTO_NO_TARGET_CLONES  // (one build for -march: CMakeLists.txt, ThreadSanitizer)
__attribute__((target_clones("avx512f", "avx2", "default")))
#endif
void RunFastBlock(const FlatFieldSetup& s, const FastPathTile& t, int x0, int count, int y, FastBlock& o) {
  const int nl = t.lights;
  const size_t pix0 = static_cast<size_t>(y) * static_cast<size_t>(s.width) + static_cast<size_t>(x0);
  alignas(64) float d[3][kFastBlock];
  alignas(64) int32_t reject[kFastBlock];
  for (int i = 0; i < count; ++i) {
    reject[i] = 0;
    o.selected[i] = o.kept[i] = o.flags[i] = 0;  // RunSelectionBlock's, if it runs
    o.sqrt_cond[i] = 0.0f;
  }
  if (s.dark) {
    const uint16_t* dp = s.dark + pix0 * static_cast<size_t>(s.dark_channels);
    const int dc = s.dark_channels;
    const int step = dc == 3 ? 1 : 0;
    for (int i = 0; i < count; ++i) {
      d[0][i] = dp[dc * i];
      d[1][i] = dp[dc * i + step];
      d[2][i] = dp[dc * i + 2 * step];
    }
  } else {
    for (int c = 0; c < 3; ++c)
      for (int i = 0; i < count; ++i) d[c][i] = t.black;
  }
  if (s.mask) {
    const uint16_t* mp = s.mask + pix0 * static_cast<size_t>(s.mask_channels);
    for (int i = 0; i < count; ++i) reject[i] |= mp[s.mask_channels * i] == 0;
  }
  for (int j = 0; j < nl; ++j) {
    const auto ju = static_cast<size_t>(j);
    const uint16_t* fp = s.frames[ju] + pix0 * 3;
    const uint16_t* wp = t.white ? s.whites[ju] + pix0 * 3 : nullptr;
    if (t.white && t.luminance) {
      LoadLight<true, true>(t, fp, wp, d, j, count, o, reject);
    } else if (t.white) {
      LoadLight<true, false>(t, fp, wp, d, j, count, o, reject);
    } else if (t.luminance) {
      LoadLight<false, true>(t, fp, wp, d, j, count, o, reject);
    } else {
      LoadLight<false, false>(t, fp, wp, d, j, count, o, reject);
    }
  }

  // A pixel whose samples are all usable (in the mask, none clipped, board fine, above the
  // noise floor) but that fails a selection test below still has exactly LoadSamples' values
  // here: the scalar path takes them from the block instead of loading them again.
  for (int i = 0; i < count; ++i) o.samples_ok[i] = !reject[i];

  // §3.2 shadow rule: ρ̄_j < w2·ρ̄, ρ̄ the mean over the (all usable) lights.
  alignas(64) float thr[kFastBlock];
  for (int i = 0; i < count; ++i) thr[i] = 0.0f;
  for (int j = 0; j < nl; ++j)
    for (int i = 0; i < count; ++i) thr[i] += o.mean[j][i];
  const float nl_f = static_cast<float>(nl);
  for (int i = 0; i < count; ++i) thr[i] = t.w2 * (thr[i] / nl_f);
  for (int i = 0; i < count; ++i) o.w2_shadow[i] = 0;
  for (int j = 0; j < nl; ++j)
    for (int i = 0; i < count; ++i) o.w2_shadow[i] |= o.mean[j][i] < thr[i];
  for (int i = 0; i < count; ++i) reject[i] |= o.w2_shadow[i];

  // Eq. (4) over all lights with the cached pseudo-inverse.
  alignas(64) float b0[kFastBlock], b1[kFastBlock], b2[kFastBlock], alb[kFastBlock];
  for (int i = 0; i < count; ++i) b0[i] = b1[i] = b2[i] = 0.0f;
  for (int j = 0; j < nl; ++j) {
    const float p0 = t.pinv[0][j], p1 = t.pinv[1][j], p2 = t.pinv[2][j];
    for (int i = 0; i < count; ++i) {
      b0[i] += p0 * o.g[j][i];
      b1[i] += p1 * o.g[j][i];
      b2[i] += p2 * o.g[j][i];
    }
  }
  alignas(64) float inv_hi[kFastBlock], inv_lo[kFastBlock], cone_min[kFastBlock];
  for (int i = 0; i < count; ++i) {
    alb[i] = std::sqrt(b0[i] * b0[i] + b1[i] * b1[i] + b2[i] * b2[i]);
    inv_hi[i] = 1.0f / (t.highlight_fraction * alb[i]);
    inv_lo[i] = 1.0f / (t.outlier_fraction * alb[i]);
    cone_min[i] = kConeMinFraction * alb[i];
    o.b[0][i] = b0[i];
    o.b[1][i] = b1[i];
    o.b[2][i] = b2[i];
    o.albedo[i] = alb[i];
    // SolvePixel's final validity test; a normal below the image plane (projected there) is
    // rare and left to it as well.
    // (bitwise, not &&: no branch in the loop, so it vectorises)
    reject[i] |= !(alb[i] > 1e-6f) | !(alb[i] <= FLT_MAX) | (b2[i] / alb[i] < kMinNormalZ);
  }

  // The two rejection tests on the first fit, with the leave-one-out residual
  // r_j / (1 − h_jj): the half-vector cone (brighter than predicted, q_j within the cone of
  // the normal) and the residual rule (behind the surface, or beyond its albedo fraction).
  for (int j = 0; j < nl; ++j) {
    if (!t.loo_ok[j]) continue;  // both tests skip a light that pins a direction alone
    const float lx = t.lx[j], ly = t.ly[j], lz = t.lz[j], omh = t.one_minus_hat[j];
    const float qx = t.qx[j], qy = t.qy[j], qz = t.qz[j], qn = t.qn[j];
    const float ccos = t.cone_cos;
    const float* __restrict g = o.g[j];
    if (t.cone && t.cone_ok[j] && t.residual) {
      RejectionTests<true, true>(g, b0, b1, b2, alb, cone_min, inv_hi, inv_lo, lx, ly, lz, omh, qx, qy, qz, qn, ccos, count, reject);
    } else if (t.cone && t.cone_ok[j]) {
      RejectionTests<true, false>(g, b0, b1, b2, alb, cone_min, inv_hi, inv_lo, lx, ly, lz, omh, qx, qy, qz, qn, ccos, count, reject);
    } else if (t.residual) {
      RejectionTests<false, true>(g, b0, b1, b2, alb, cone_min, inv_hi, inv_lo, lx, ly, lz, omh, qx, qy, qz, qn, ccos, count, reject);
    }
  }

  // The normal, the RMS residual and the confidence (SolvePixel's end).
  alignas(64) float ss[kFastBlock];
  for (int i = 0; i < count; ++i) {
    o.n[0][i] = b0[i] / alb[i];
    o.n[1][i] = b1[i] / alb[i];
    o.n[2][i] = b2[i] / alb[i];
    reject[i] |= o.n[2][i] < 0.0f;
    ss[i] = 0.0f;
  }
  for (int j = 0; j < nl; ++j) {
    const float lx = t.lx[j], ly = t.ly[j], lz = t.lz[j];
    for (int i = 0; i < count; ++i) {
      const float e = o.g[j][i] - (b0[i] * lx + b1[i] * ly + b2[i] * lz);
      ss[i] += e * e;
    }
  }
  for (int i = 0; i < count; ++i) {
    const float rms = std::sqrt(ss[i] / nl_f) / alb[i];
    const float e = rms / 0.1f;
    const float c_fit = 1.0f / (1.0f + e * e);
    const float v = t.conf_count_cond * c_fit;
    o.q[i] = v < 1e-3f ? 1e-3f : (1.0f < v ? 1.0f : v);
  }

  // Eq. (6) as the robust rule fits it (least squares of I′_j = ρ′ cos θ_j over the lights
  // with cos θ ≥ min_cos), then σ = M ρ′ (eq. 8) and the bound envelope of SolveReflectance.
  alignas(64) float a0[kFastBlock], a1[kFastBlock], a2[kFastBlock], wsum[kFastBlock];
  for (int i = 0; i < count; ++i) a0[i] = a1[i] = a2[i] = wsum[i] = 0.0f;
  for (int j = 0; j < nl; ++j) {
    const float lx = t.lx[j], ly = t.ly[j], lz = t.lz[j], mc = t.min_cos;
    alignas(64) float w[kFastBlock];
    for (int i = 0; i < count; ++i) {
      const float c = o.n[0][i] * lx + (o.n[1][i] * ly + o.n[2][i] * lz);
      w[i] = c < mc ? 0.0f : c;  // a skipped light adds exactly ±0 (a select, not a branch)
    }
    for (int i = 0; i < count; ++i) {
      a0[i] += o.f[j][0][i] * w[i];
      a1[i] += o.f[j][1][i] * w[i];
      a2[i] += o.f[j][2][i] * w[i];
      wsum[i] += w[i] * w[i];
    }
  }
  alignas(64) int32_t envelope_out[kFastBlock];
  float m[3][3], row_max[3], row_min[3];
  for (int k = 0; k < 3; ++k) {
    for (int c = 0; c < 3; ++c) m[k][c] = t.solve[k][c];
    row_max[k] = t.row_max[k];
    row_min[k] = t.row_min[k];
  }
  const float bound_lo = t.bound_lo, bound_hi = t.bound_hi;
  for (int i = 0; i < count; ++i) {
    reject[i] |= !(wsum[i] > 0.0f);
    const float r0 = a0[i] / wsum[i], r1 = a1[i] / wsum[i], r2 = a2[i] / wsum[i];
    o.rho[0][i] = r0;
    o.rho[1][i] = r1;
    o.rho[2][i] = r2;
    float upper = 0.0f, lower = 0.0f;
    int32_t bad = 0;
    for (int k = 0; k < 3; ++k) {
      const float sk = m[k][0] * r0 + (m[k][1] * r1 + m[k][2] * r2);
      o.sigma[k][i] = sk;
      bad |= !(std::fabs(sk) <= FLT_MAX);
      const float hi = sk * row_max[k];
      const float lo = sk * row_min[k];
      upper += hi < lo ? lo : hi;  // std::max(hi, lo), as SolveReflectance
      lower += lo < hi ? lo : hi;  // std::min(hi, lo)
    }
    reject[i] |= bad;
    envelope_out[i] = !(upper <= bound_hi) | !(lower >= bound_lo);
  }
  for (int i = 0; i < count; ++i) o.clean[i] = !reject[i];

  // Outside the envelope (rare): the per-wavelength check of SolveReflectance.
  for (int i = 0; i < count; ++i) {
    if (!o.clean[i] || !envelope_out[i]) continue;
    const Eigen::Vector3f sigma(o.sigma[0][i], o.sigma[1][i], o.sigma[2][i]);
    bool out = false;
    for (int r = 0; r < t.check_count && !out; ++r) {
      const float v = t.check_rows[r].dot(sigma);
      out = v < t.bound_lo || v > t.bound_hi;
    }
    if (out && t.has_bounded_solve) o.clean[i] = 0;  // the bounded solve: scalar path
  }
}

}  // namespace impasto::estimator
