// SolvePixel's cone and residual rejection steps vectorised across pixels (fast_pass.h).
//
// The pixels RunFastBlock hands on are mostly noise-level cone drops of clean Lambertian
// pixels (on the benchmark stack 38 % of all pixels, 1-3 drops each).  Here each pixel keeps
// its own kept-light bitmask; its subset's pseudo-inverse rows, 1 − h_jj and √cond come by
// vector gathers from the flat copy of the eager cache (distant lamps) or from the geometry
// tile's table, filled from the tile's lazy solver on first use of a subset (near lamps).
// Every step of SolvePixel runs as selects over the pixels of the block: the same operations
// in the same order, so the same bits (FastPass.* tests).  Pixels with a w2 shadow or an
// unusable sample never come here.
#include <algorithm>
#include <cfloat>
#include <cmath>

#include "estimator/fast_pass.h"

namespace impasto::estimator {

namespace {

// Copies one subset's solve into the flat table; an unfilled solve gives zero entries, not
// accepted (a lazy table reuses its memory, so nothing of an earlier tile may stay).
void StoreSubset(uint32_t mask, const SubsetSolve& e, FastSelectionTable& t) {
  const auto nu = static_cast<size_t>(t.lights);
  if (e.pinv.size() != 3 * nu || e.hat.size() != nu) {  // never filled: not accepted
    std::fill_n(t.pinv.begin() + static_cast<std::ptrdiff_t>(mask * 3 * nu), 3 * nu, 0.0f);
    std::fill_n(t.one_minus_hat.begin() + static_cast<std::ptrdiff_t>(mask * nu), nu, 0.0f);
    t.sqrt_cond[mask] = 0.0f;
    t.accept[mask] = 0;
    return;
  }
  std::copy(e.pinv.begin(), e.pinv.end(), t.pinv.begin() + static_cast<std::ptrdiff_t>(mask * 3 * nu));
  for (size_t j = 0; j < nu; ++j) t.one_minus_hat[mask * nu + j] = 1.0f - e.hat[j];
  t.sqrt_cond[mask] = std::min(e.sqrt_cond, kMaxReportedSqrtCond);
  t.accept[mask] = e.solvable && (!t.enforce_cond || e.sqrt_cond <= t.max_sqrt_cond) ? 1 : 0;
}

void InitTable(int n, const SelectionParams& p, FastSelectionTable& t) {
  const size_t masks = size_t{1} << n;
  const auto nu = static_cast<size_t>(n);
  t.lights = n;
  t.pinv.assign(masks * 3 * nu, 0.0f);
  t.one_minus_hat.assign(masks * nu, 0.0f);
  t.sqrt_cond.assign(masks, 0.0f);
  t.accept.assign(masks, 0);
  t.enforce_cond = p.enforce_min_kept;
  t.max_sqrt_cond = p.max_sqrt_cond;
  t.floor_count = p.enforce_min_kept ? std::max(3, std::min(p.min_kept, n)) : 3;
  t.cone_drops = p.specular_cone_cos < 1.0f ? p.specular_cone_drops : 0;
  t.max_rejections = p.residual_rejection ? p.max_rejections : 0;
}

// Lazy table: the subset `mask` from the tile's solver, on first use.  Out of line, so the
// vector loops stay free of it; called before any load of the entry.
__attribute__((noinline)) void FillSubset(FastSelectionTable& t, uint32_t mask) {
  if (t.filled[mask]) return;
  uint8_t flags[kFastMaxLights];
  for (int j = 0; j < t.lights; ++j) flags[j] = (mask >> j) & 1u;
  StoreSubset(mask, t.lazy->Get(mask, flags), t);
  t.filled[mask] = 1;
}

}  // namespace

void BuildFastSelectionTable(const FlatFieldSetup& s, const SelectionParams& p, const SubsetSolver& eager,
                             FastSelectionTable& t) {
  t.enabled = false;
  const int n = s.lights;
  if (!p.fast_path || p.selection != Selection::kRobust || p.apply_w1 || p.paper_average || s.channels != 3 ||
      s.near_lights || !eager.cached() || n < 3 || n > kFastMaxLights) {
    return;
  }
  InitTable(n, p, t);
  t.lazy = nullptr;
  for (uint32_t mask = 0; mask < (1u << n); ++mask) StoreSubset(mask, eager.GetEager(mask), t);
  t.enabled = true;
}

void BuildTileSelectionTable(const FlatFieldSetup& s, const SelectionParams& p, const FastPathTile& tile,
                             SubsetSolver& solver, FastSelectionTable& t) {
  t.enabled = false;
  const int n = s.lights;
  // PrepareFastPathTile has checked the rule, the channels, the light count and the cache.
  if (!tile.enabled || !solver.cached() || n < 3 || n > kFastMaxLights) return;
  const size_t masks = size_t{1} << n;
  if (t.lights != n || t.accept.size() != masks) InitTable(n, p, t);
  // Unfilled entries are never read (FillSubset runs first), so only the marks are cleared.
  t.filled.assign(masks, 0);
  t.lazy = &solver;
  t.enabled = true;
}

namespace {

// Eq. (4) with each pixel's own subset: b = Σ_j pinv[mask][·][j] I′_j in light order (the
// dropped lights' entries are 0, as in SolvePixel's Fit), and the albedo |b|.
__attribute__((always_inline)) inline void FitMasked(const float* __restrict pinv, int nl, int m,
                                                     const int32_t* __restrict mask,
                                                     const float (&g)[kFastMaxLights][kFastBlock], float* __restrict b0,
                                                     float* __restrict b1, float* __restrict b2,
                                                     float* __restrict alb) {
  for (int k = 0; k < m; ++k) b0[k] = b1[k] = b2[k] = 0.0f;
  for (int j = 0; j < nl; ++j) {
    for (int k = 0; k < m; ++k) {
      const int base = mask[k] * 3 * nl + j;
      b0[k] += pinv[base] * g[j][k];
      b1[k] += pinv[base + nl] * g[j][k];
      b2[k] += pinv[base + 2 * nl] * g[j][k];
    }
  }
  for (int k = 0; k < m; ++k) alb[k] = std::sqrt(b0[k] * b0[k] + b1[k] * b1[k] + b2[k] * b2[k]);
}

}  // namespace

#ifndef IMPASTO_NO_TARGET_CLONES  // (one build for -march: CMakeLists.txt, ThreadSanitizer)
__attribute__((target_clones("avx512f", "avx2", "default")))
#endif
void RunSelectionBlock(const FastPathTile& t, FastSelectionTable& tab, int count, FastBlock& o) {
  const int nl = tab.lights;
  int idx[kFastBlock];
  int m = 0;
  for (int i = 0; i < count; ++i) {
    o.selected[i] = 0;
    if (o.samples_ok[i] && !o.w2_shadow[i] && !o.clean[i]) idx[m++] = i;
  }
  if (m == 0) return;
  // Padded to whole 16-lane vectors with copies of the first pixel (results ignored): with
  // ~20 pixels a block, the scalar remainder loops would otherwise cost as much as the rest.
  const int m_out = m;
  for (; (m & 15) != 0; ++m) idx[m] = idx[0];
  alignas(64) float g[kFastMaxLights][kFastBlock], f[kFastMaxLights][3][kFastBlock];
  for (int j = 0; j < nl; ++j) {
    for (int k = 0; k < m; ++k) g[j][k] = o.g[j][idx[k]];
    for (int c = 0; c < 3; ++c)
      for (int k = 0; k < m; ++k) f[j][c][k] = o.f[j][c][idx[k]];
  }
  alignas(64) int32_t mask[kFastBlock], cnt[kFastBlock], flags[kFastBlock], best[kFastBlock], active[kFastBlock];
  alignas(64) float b0[kFastBlock], b1[kFastBlock], b2[kFastBlock], alb[kFastBlock], best_v[kFastBlock];
  const int32_t full = (1 << nl) - 1;
  // The all-lights fit is RunFastBlock's (same pseudo-inverse, same order: the same bits);
  // a subset is refitted only when some pixel's mask changed since the last fit (SolvePixel
  // reuses its fit likewise), which halves the gathers.
  for (int k = 0; k < m; ++k) {
    mask[k] = full;
    cnt[k] = nl;
    flags[k] = 0;
    b0[k] = o.b[0][idx[k]];
    b1[k] = o.b[1][idx[k]];
    b2[k] = o.b[2][idx[k]];
    alb[k] = o.albedo[idx[k]];
  }
  bool stale = false;
  // Not __restrict: a lazy table (near lamps) is written by FillSubset between the loads.  The
  // vectors are sized once per table, so the pointers stay valid.
  const bool lazy = tab.lazy != nullptr;
  if (lazy) FillSubset(tab, static_cast<uint32_t>(full));
  const float* pinv = tab.pinv.data();
  const float* omh_t = tab.one_minus_hat.data();
  const int32_t* accept = tab.accept.data();
  const int floor_count = tab.floor_count;
  // bit_of[b + 1] = 1 << b, bit_of[0] = 0 (b = −1: nothing dropped): a gather, where a
  // variable shift would stop the vectoriser.
  int32_t bit_of[kFastMaxLights + 1];
  bit_of[0] = 0;
  for (int j = 0; j < nl; ++j) bit_of[j + 1] = 1 << j;

  // Model-based highlight rejection (SolvePixel step 2): the kept light with q_j closest to
  // the normal among the brighter-than-predicted ones, dropped when the subset stays valid.
  for (int d = 0; d < tab.cone_drops; ++d) {
    if (stale) FitMasked(pinv, nl, m, mask, g, b0, b1, b2, alb);
    stale = false;
    for (int k = 0; k < m; ++k) {
      best[k] = -1;
      best_v[k] = t.cone_cos;
    }
    for (int j = 0; j < nl; ++j) {
      const float lx = t.lx[j], ly = t.ly[j], lz = t.lz[j];
      const float qx = t.qx[j], qy = t.qy[j], qz = t.qz[j], qn = t.qn[j];
      const int32_t qn_ok = qn > 1e-6f;
      for (int k = 0; k < m; ++k) {
        const int32_t kept = (mask[k] >> j) & 1;
        const float omh = omh_t[mask[k] * nl + j];
        const float pred = b0[k] * lx + b1[k] * ly + b2[k] * lz;
        const float loo = (g[j][k] - pred) / omh;
        const float c = (b0[k] * qx + b1[k] * qy + b2[k] * qz) / (alb[k] * qn);
        const int32_t cand = kept & (alb[k] > 0.0f) & (omh >= kMinOneMinusHat) &
                             (loo > kConeMinFraction * alb[k]) & qn_ok & (c > best_v[k]);
        best[k] = cand ? j : best[k];
        best_v[k] = cand ? c : best_v[k];
      }
    }
    int32_t any = 0;
    if (lazy) {
      for (int k = 0; k < m; ++k) FillSubset(tab, static_cast<uint32_t>(mask[k] & ~bit_of[best[k] + 1]));
    }
    for (int k = 0; k < m; ++k) {
      const int32_t trial = mask[k] & ~bit_of[best[k] + 1];
      const int32_t take = (best[k] >= 0) & (cnt[k] - 1 >= floor_count) & (accept[trial] != 0);
      mask[k] = take ? trial : mask[k];
      cnt[k] -= take;
      flags[k] |= take ? kFlagHighlight : 0;
      best[k] = take;
    }
    for (int k = 0; k < m; ++k) any |= best[k];
    if (!any) break;
    stale = true;  // no mask changed: every further iteration would repeat this one
  }

  // Residual rejection (SolvePixel step 3): the largest leave-one-out score above 1 goes,
  // else the next largest, while the subset it leaves is not accepted.
  alignas(64) float score[kFastMaxLights][kFastBlock], resid[kFastMaxLights][kFastBlock];
  alignas(64) float inv_hi[kFastBlock], inv_lo[kFastBlock];
  alignas(64) int32_t removed[kFastBlock], trying[kFastBlock];
  for (int k = 0; k < m; ++k) active[k] = 1;
  for (int it = 0; it < tab.max_rejections; ++it) {
    int32_t any_left = 0;
    for (int k = 0; k < m; ++k) {
      active[k] &= cnt[k] > floor_count;
      any_left |= active[k];
    }
    if (!any_left) break;  // SolvePixel has left this loop for every pixel
    if (stale) FitMasked(pinv, nl, m, mask, g, b0, b1, b2, alb);
    stale = false;
    for (int k = 0; k < m; ++k) {
      active[k] &= alb[k] > 0.0f;
      inv_hi[k] = 1.0f / (t.highlight_fraction * alb[k]);
      inv_lo[k] = 1.0f / (t.outlier_fraction * alb[k]);
      removed[k] = -1;
      trying[k] = active[k];
    }
    for (int j = 0; j < nl; ++j) {
      const float lx = t.lx[j], ly = t.ly[j], lz = t.lz[j];
      for (int k = 0; k < m; ++k) {
        const int32_t kept = (mask[k] >> j) & 1;
        const float pred = b0[k] * lx + b1[k] * ly + b2[k] * lz;
        const float r = g[j][k] - pred;
        const float omh = omh_t[mask[k] * nl + j];
        const float loo = r / omh;
        const float s_hi = loo * inv_hi[k], s_lo = -loo * inv_lo[k];
        const float s = pred <= 0.0f ? FLT_MAX : (loo > 0.0f ? s_hi : s_lo);
        score[j][k] = kept & (omh >= kMinOneMinusHat) ? s : -1.0f;
        resid[j][k] = r;
      }
    }
    int32_t any_active = 0;
    for (int k = 0; k < m; ++k) any_active |= active[k];
    if (!any_active) break;  // SolvePixel has left this loop for every pixel
    for (int tries = 0; tries < nl; ++tries) {
      for (int k = 0; k < m; ++k) {
        best[k] = -1;
        best_v[k] = 0.0f;
      }
      for (int j = 0; j < nl; ++j) {
        for (int k = 0; k < m; ++k) {
          const float s = score[j][k];
          const int32_t take = (s > 1.0f) & ((best[k] < 0) | (s > best_v[k]));
          best[k] = take ? j : best[k];
          best_v[k] = take ? s : best_v[k];
        }
      }
      int32_t any_trying = 0;
      if (lazy) {
        for (int k = 0; k < m; ++k) FillSubset(tab, static_cast<uint32_t>(mask[k] & ~bit_of[best[k] + 1]));
      }
      for (int k = 0; k < m; ++k) {
        const int32_t trial = mask[k] & ~bit_of[best[k] + 1];
        const int32_t go = trying[k] & (best[k] >= 0);
        const int32_t ok = go & (accept[trial] != 0);
        removed[k] = ok ? best[k] : removed[k];
        mask[k] = ok ? trial : mask[k];
        trying[k] = go & !ok;  // refused: the next largest score is tried
      }
      for (int k = 0; k < m; ++k) any_trying |= trying[k];
      if (!any_trying) break;
      for (int j = 0; j < nl; ++j)
        for (int k = 0; k < m; ++k) score[j][k] = trying[k] & (best[k] == j) ? -1.0f : score[j][k];
    }
    for (int k = 0; k < m; ++k) stale |= removed[k] >= 0;
    for (int k = 0; k < m; ++k) {
      active[k] &= removed[k] >= 0;
      float r = 0.0f;
      for (int j = 0; j < nl; ++j) r = removed[k] == j ? resid[j][k] : r;
      cnt[k] -= active[k];
      flags[k] |= active[k] ? (r > 0.0f ? kFlagHighlight : kFlagShadow) : 0;
    }
  }

  // SolvePixel's end and SolveReflectance over each pixel's kept lights (as fast_pass.cpp).
  if (stale) FitMasked(pinv, nl, m, mask, g, b0, b1, b2, alb);
  alignas(64) float n0[kFastBlock], n1[kFastBlock], n2[kFastBlock], ss[kFastBlock], a0[kFastBlock], a1[kFastBlock],
      a2[kFastBlock], wsum[kFastBlock];
  alignas(64) int32_t ok[kFastBlock];
  for (int k = 0; k < m; ++k) {
    ok[k] = (alb[k] > 1e-6f) & (alb[k] <= FLT_MAX) & !(b2[k] / alb[k] < kMinNormalZ);
    n0[k] = b0[k] / alb[k];
    n1[k] = b1[k] / alb[k];
    n2[k] = b2[k] / alb[k];
    ok[k] &= !(n2[k] < 0.0f);  // the projection onto n_z = 0 is left to SolvePixel
    ss[k] = wsum[k] = a0[k] = a1[k] = a2[k] = 0.0f;
  }
  for (int j = 0; j < nl; ++j) {
    const float lx = t.lx[j], ly = t.ly[j], lz = t.lz[j], mc = t.min_cos;
    alignas(64) float w[kFastBlock];
    for (int k = 0; k < m; ++k) {
      const int32_t kept = (mask[k] >> j) & 1;
      const float e = g[j][k] - (b0[k] * lx + b1[k] * ly + b2[k] * lz);
      const float e2 = e * e;
      const float c = n0[k] * lx + (n1[k] * ly + n2[k] * lz);
      const int32_t use = kept & (c >= mc || c != c);  // !(c < mc), NaN kept as SolveReflectance
      ss[k] += kept ? e2 : 0.0f;
      w[k] = use ? c : 0.0f;
    }
    for (int k = 0; k < m; ++k) {
      a0[k] += f[j][0][k] * w[k];
      a1[k] += f[j][1][k] * w[k];
      a2[k] += f[j][2][k] * w[k];
      wsum[k] += w[k] * w[k];
    }
  }
  alignas(64) float q[kFastBlock], sc[kFastBlock], rho[3][kFastBlock], sigma[3][kFastBlock];
  const float* sc_t = tab.sqrt_cond.data();
  for (int k = 0; k < m; ++k) {
    sc[k] = sc_t[mask[k]];
    const float rms = std::sqrt(ss[k] / static_cast<float>(cnt[k])) / alb[k];
    // Confidence(): clamp(c_count · c_cond · c_fit, 1e-3, 1), std::clamp/min/max spelt out.
    const float cc = (static_cast<float>(cnt[k]) - 2.0f) / 3.0f;
    const float c_count = cc < 0.0f ? 0.0f : (1.0f < cc ? 1.0f : cc);
    const float sc_floor = sc[k] < 1e-6f ? 1e-6f : sc[k];
    const float cd = 3.0f / sc_floor;
    const float c_cond = cd < 1.0f ? cd : 1.0f;
    const float e = rms / 0.1f;
    const float c_fit = 1.0f / (1.0f + e * e);
    const float v = c_count * c_cond * c_fit;
    q[k] = v < 1e-3f ? 1e-3f : (1.0f < v ? 1.0f : v);
    ok[k] &= wsum[k] > 0.0f;
    const float r0 = a0[k] / wsum[k], r1 = a1[k] / wsum[k], r2 = a2[k] / wsum[k];
    rho[0][k] = r0;
    rho[1][k] = r1;
    rho[2][k] = r2;
    float upper = 0.0f, lower = 0.0f;
    int32_t finite = 1;
    for (int c = 0; c < 3; ++c) {
      const float sk = t.solve[c][0] * r0 + (t.solve[c][1] * r1 + t.solve[c][2] * r2);
      sigma[c][k] = sk;
      finite &= std::fabs(sk) <= FLT_MAX;
      const float hi = sk * t.row_max[c];
      const float lo = sk * t.row_min[c];
      upper += hi < lo ? lo : hi;
      lower += lo < hi ? lo : hi;
    }
    // Outside the envelope the per-wavelength check (and maybe the bounded solve) is the
    // scalar path's.
    ok[k] &= finite & (upper <= t.bound_hi) & (lower >= t.bound_lo);
  }
  for (int k = 0; k < m_out; ++k) {
    if (!ok[k]) continue;
    const int i = idx[k];
    o.selected[i] = 1;
    o.n[0][i] = n0[k];
    o.n[1][i] = n1[k];
    o.n[2][i] = n2[k];
    for (int c = 0; c < 3; ++c) {
      o.rho[c][i] = rho[c][k];
      o.sigma[c][i] = sigma[c][k];
    }
    o.q[i] = q[k];
    o.kept[i] = cnt[k];
    o.flags[i] = flags[k];
    o.sqrt_cond[i] = sc[k];
  }
}

}  // namespace impasto::estimator
