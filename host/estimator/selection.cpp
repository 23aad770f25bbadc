// Selection, eq. (4) normals, eqs (6)-(8) reflectance, eq. (16) highlights; see selection.h.
#include "estimator/selection.h"

#include <algorithm>
#include <cmath>

namespace impasto::estimator {

namespace {

inline uint32_t MaskOf(const uint8_t* kept, int lights) {
  if (lights > kMaxCachedLights) return 0;
  uint32_t m = 0;
  for (int j = 0; j < lights; ++j) m |= static_cast<uint32_t>(kept[j]) << j;
  return m;
}

inline void Fit(const SubsetSolve& sol, const float* g, int lights, float b[3]) {
  b[0] = b[1] = b[2] = 0.0f;
  const float* p0 = sol.pinv.data();
  const float* p1 = p0 + lights;
  const float* p2 = p1 + lights;
  for (int j = 0; j < lights; ++j) {
    b[0] += p0[j] * g[j];
    b[1] += p1[j] * g[j];
    b[2] += p2[j] * g[j];
  }
}

inline float Dot(const float b[3], const Eigen::Vector3f& l) {
  return b[0] * l.x() + b[1] * l.y() + b[2] * l.z();
}

}  // namespace

float Confidence(int kept, float sqrt_cond, float rms_relative) {
  // Kept count: 3 lights determine a normal with no check at all; ≥ 5 leave two redundant.
  const float c_count = std::clamp((static_cast<float>(kept) - 2.0f) / 3.0f, 0.0f, 1.0f);
  // METHOD.md: DiLiGenT error climbs with √cond (< 5: ~8°, 20-100: ~50°); the booth's full
  // 9-lamp set has √cond ≈ 1.6, so full trust up to 3.
  const float c_cond = std::min(1.0f, 3.0f / std::max(sqrt_cond, 1e-6f));
  // A Lambertian residual of 10 % of the albedo halves the trust.
  const float e = rms_relative / 0.1f;
  const float c_fit = 1.0f / (1.0f + e * e);
  return std::clamp(c_count * c_cond * c_fit, 1e-3f, 1.0f);
}

void SolvePixel(const SelectionParams& p, const std::vector<Eigen::Vector3f>& dirs, int lights,
                SubsetSolver& solver, const PixelSamples& ps, PixelResult& r) {
  uint8_t* kept = r.kept_flags;
  uint8_t readmit[kMaxLights];
  // ρ̄: mean of ρ̄_j over the lights (§3.2).
  float sum = 0.0f;
  int n_sum = 0;
  for (int j = 0; j < lights; ++j) {
    if (ps.unusable[j]) continue;
    sum += ps.mean[j];
    ++n_sum;
  }
  const float rho_bar = n_sum > 0 ? sum / static_cast<float>(n_sum) : 0.0f;
  int usable = 0;
  int count = 0;
  for (int j = 0; j < lights; ++j) {
    readmit[j] = 0;
    kept[j] = 0;
    if (ps.unusable[j]) continue;
    if (ps.saturated[j]) r.flags |= kFlagSaturated;
    if (p.selection == Selection::kNone) {
      kept[j] = 1;
      ++usable;
      ++count;
      continue;
    }
    if (ps.saturated[j]) continue;  // a clipped value is never re-admitted
    ++usable;
    bool drop = false;
    if (ps.below_floor[j] || ps.mean[j] < p.w2 * rho_bar) {  // shadow (§3.2 w2, noise floor)
      r.flags |= kFlagShadow;
      drop = true;
    } else if (p.apply_w1 && ps.mean[j] > p.w1 * rho_bar) {  // highlight (§3.2 w1)
      r.flags |= kFlagHighlight;
      drop = true;
    }
    kept[j] = drop ? 0 : 1;
    // Samples in the noise floor carry no information: never re-admitted.
    readmit[j] = drop && !ps.below_floor[j] ? 1 : 0;
    count += drop ? 0 : 1;
  }
  uint32_t mask = MaskOf(kept, lights);
  float b[3] = {0.0f, 0.0f, 0.0f};
  // The steps below often refit an unchanged kept set: with a cached solver the mask names
  // the set, so the last fit is reused (the same arithmetic, done once).
  const bool mask_names_set = lights <= kMaxCachedLights;
  uint32_t fitted_mask = ~0u;
  auto fit = [&](const SubsetSolve& sol) {
    if (mask_names_set && fitted_mask == mask) return;
    Fit(sol, ps.g, lights, b);
    fitted_mask = mask;
  };

  // Improvement: a minimum kept count and a √cond bound; the least outlying dropped samples
  // come back until both hold (METHOD.md: the w1 rule leaves ill-conditioned subsets).
  if (p.enforce_min_kept) {
    const int target = std::min(p.min_kept, usable);
    for (int iter = 0; iter < lights; ++iter) {
      const SubsetSolve& sol = solver.Get(mask, kept);
      if (count >= target && sol.solvable && sol.sqrt_cond <= p.max_sqrt_cond) break;
      const bool have_fit = sol.solvable;
      if (have_fit) fit(sol);
      int best = -1;
      float best_e = 0.0f;
      for (int j = 0; j < lights; ++j) {
        if (!readmit[j]) continue;
        const float e = have_fit ? std::abs(ps.g[j] - Dot(b, dirs[static_cast<size_t>(j)]))
                                 : std::abs(ps.mean[j] - rho_bar);
        if (best < 0 || e < best_e) {
          best = j;
          best_e = e;
        }
      }
      if (best < 0) break;
      kept[best] = 1;
      readmit[best] = 0;
      ++count;
      mask = MaskOf(kept, lights);
    }
  }

  // Improvement: model-based highlight rejection.  The varnish lobe (eqs 10-11) peaks where
  // the normal meets the half vector q_j = (l_j + v)/|l_j + v|; a kept sample whose q_j lies
  // within `specular_cone` of the current normal and that is brighter than the others predict
  // (positive leave-one-out residual) is a highlight, whatever its size.
  for (int drop = 0; drop < p.specular_cone_drops && p.specular_cone_cos < 1.0f; ++drop) {
    const SubsetSolve& sol = solver.Get(mask, kept);
    const int floor_count = p.enforce_min_kept ? std::max(3, std::min(p.min_kept, usable)) : 3;
    if (sol.solvable) {
      fit(sol);
      const float albedo = std::sqrt(b[0] * b[0] + b[1] * b[1] + b[2] * b[2]);
      int best = -1;
      float best_cos = p.specular_cone_cos;
      for (int j = 0; j < lights && albedo > 0.0f; ++j) {
        if (!kept[j]) continue;
        const Eigen::Vector3f& l = dirs[static_cast<size_t>(j)];
        const float omh = 1.0f - sol.hat[static_cast<size_t>(j)];
        // Brighter than predicted by more than quantisation: a clean Lambertian pixel keeps
        // all its samples (its q_j are all inside the cone).  Tested first: it is cheap and
        // rarely true, so the half vector's square root and division are rarely needed.
        if (!(omh >= kMinOneMinusHat && (ps.g[j] - Dot(b, l)) / omh > kConeMinFraction * albedo)) continue;
        Eigen::Vector3f q(l.x(), l.y(), l.z() + 1.0f);
        const float qn = q.norm();
        if (!(qn > 1e-6f)) continue;
        const float c = (b[0] * q.x() + b[1] * q.y() + b[2] * q.z()) / (albedo * qn);
        if (c > best_cos) {
          best = j;
          best_cos = c;
        }
      }
      if (best >= 0 && count - 1 >= floor_count) {
        kept[best] = 0;
        const uint32_t trial = MaskOf(kept, lights);
        const SubsetSolve& t = solver.Get(trial, kept);
        if (t.solvable && (!p.enforce_min_kept || t.sqrt_cond <= p.max_sqrt_cond)) {
          mask = trial;
          --count;
          r.flags |= kFlagHighlight;
        } else {
          kept[best] = 1;
        }
      }
    }
  }

  // Improvement: residual-based rejection.  Drop the kept sample with the largest
  // leave-one-out Lambertian residual |r_j| / (1 − h_jj) while it exceeds a fraction of the
  // albedo; a light the fit puts behind the surface (b·l_j ≤ 0) goes first (attached shadow).
  if (p.residual_rejection) {
    const int floor_count = p.enforce_min_kept ? std::max(3, std::min(p.min_kept, usable)) : 3;
    float score[kMaxLights];
    float resid[kMaxLights];
    for (int it = 0; it < p.max_rejections && count > floor_count; ++it) {
      const SubsetSolve& sol = solver.Get(mask, kept);
      if (!sol.solvable) break;
      fit(sol);
      const float albedo = std::sqrt(b[0] * b[0] + b[1] * b[1] + b[2] * b[2]);
      if (!(albedo > 0.0f)) break;
      // Scores are in units of their threshold: brighter-than-predicted samples (highlights)
      // against highlight_fraction, darker ones (shadows, grazing falloff) against
      // outlier_fraction.
      const float inv_hi = 1.0f / (p.highlight_fraction * albedo);
      const float inv_lo = 1.0f / (p.outlier_fraction * albedo);
      const float threshold = 1.0f;
      for (int j = 0; j < lights; ++j) {
        score[j] = -1.0f;
        if (!kept[j]) continue;
        const float pred = Dot(b, dirs[static_cast<size_t>(j)]);
        resid[j] = ps.g[j] - pred;
        const float omh = 1.0f - sol.hat[static_cast<size_t>(j)];
        if (omh < kMinOneMinusHat) continue;
        const float loo = resid[j] / omh;
        score[j] = pred <= 0.0f ? std::numeric_limits<float>::max()
                                : (loo > 0.0f ? loo * inv_hi : -loo * inv_lo);
      }
      int removed = -1;
      for (int tries = 0; tries < count; ++tries) {
        int best = -1;
        for (int j = 0; j < lights; ++j) {
          if (score[j] > threshold && (best < 0 || score[j] > score[best])) best = j;
        }
        if (best < 0) break;
        kept[best] = 0;
        const uint32_t trial = MaskOf(kept, lights);
        const SubsetSolve& t = solver.Get(trial, kept);
        const bool ok = t.solvable && (!p.enforce_min_kept || t.sqrt_cond <= p.max_sqrt_cond);
        if (ok) {
          removed = best;
          mask = trial;
          break;
        }
        kept[best] = 1;
        score[best] = -1.0f;
      }
      if (removed < 0) break;
      --count;
      r.flags |= resid[removed] > 0.0f ? kFlagHighlight : kFlagShadow;
    }
  }

  const SubsetSolve& sol = solver.Get(mask, kept);
  r.kept = count;
  r.sqrt_cond = std::min(sol.sqrt_cond, kMaxReportedSqrtCond);
  if (!sol.solvable) {
    r.flags |= kFlagInvalid;
    return;
  }
  fit(sol);
  const float albedo = std::sqrt(b[0] * b[0] + b[1] * b[1] + b[2] * b[2]);
  if (!(albedo > 1e-6f) || !std::isfinite(albedo) || b[2] / albedo < kMinNormalZ) {
    r.flags |= kFlagInvalid;
    return;
  }
  float n[3] = {b[0] / albedo, b[1] / albedo, b[2] / albedo};
  if (n[2] < 0.0f) {  // slightly behind the image plane: the nearest visible normal
    const float t = std::sqrt(n[0] * n[0] + n[1] * n[1]);
    n[0] /= t;
    n[1] /= t;
    n[2] = 0.0f;
  }
  float ss = 0.0f;
  for (int j = 0; j < lights; ++j) {
    if (!kept[j]) continue;
    const float e = ps.g[j] - Dot(b, dirs[static_cast<size_t>(j)]);
    ss += e * e;
  }
  r.rms_relative = std::sqrt(ss / static_cast<float>(count)) / albedo;
  r.n[0] = n[0];
  r.n[1] = n[1];
  r.n[2] = n[2];
  r.albedo = albedo;
  r.valid = true;
  r.q = Confidence(count, r.sqrt_cond, r.rms_relative);
}

void SolveReflectance(const SelectionParams& p, const std::vector<Eigen::Vector3f>& dirs, int lights,
                      const ReflectanceStep& refl, const PixelSamples& ps, PixelResult& r) {
  if (!r.valid) return;
  const Eigen::Vector3f n(r.n[0], r.n[1], r.n[2]);
  float acc[3] = {0.0f, 0.0f, 0.0f};
  float weight = 0.0f;
  for (int j = 0; j < lights; ++j) {
    if (!r.kept_flags[j]) continue;
    const float c = n.dot(dirs[static_cast<size_t>(j)]);
    if (c < p.min_cos_reflectance) continue;
    if (p.paper_average) {  // eq. (6) as published: average of I′/cos θ over the kept lights
      for (int k = 0; k < 3; ++k) acc[k] += ps.f[j][k] / c;
      weight += 1.0f;
    } else {  // least squares of I′_j = ρ′ cos θ_j: the same model, less noise at low cos θ
      for (int k = 0; k < 3; ++k) acc[k] += ps.f[j][k] * c;
      weight += c * c;
    }
  }
  if (!(weight > 0.0f)) {
    // Every kept light grazes the surface: ρ′ would divide by cos θ → 0 (eq. 6).
    r = PixelResult{.n = {0.0f, 0.0f, 1.0f}, .kept = r.kept, .flags = static_cast<uint8_t>(r.flags | kFlagInvalid)};
    return;
  }
  const Eigen::Vector3f rho(acc[0] / weight, acc[1] / weight, acc[2] / weight);
  Eigen::Vector3f sigma = refl.solve * rho;  // eq. (8)
  // Float pre-check of Solve's own bounds, 1e-4 inside them so that float round-off (~1e-6
  // here) never skips a pixel the double-precision check in Solve would bound.  Passing it
  // means Solve would return this σ unchanged.
  bool out_of_bounds = !sigma.allFinite();
  const float lo = refl.check_lo + kBoundCheckMargin;
  const float hi = refl.check_hi - kBoundCheckMargin;
  // Envelope first: Σ_k of the extreme of σ_k·S_k(λ) over λ bounds Ŝ(λ) at every λ; when
  // that is inside, no row can be outside (NaN from an infinite envelope fails the test).
  float upper = 0.0f;
  float lower = 0.0f;
  for (int k = 0; k < 3; ++k) {
    const float a = sigma[k] * refl.check_row_max[k];
    const float c = sigma[k] * refl.check_row_min[k];
    upper += std::max(a, c);
    lower += std::min(a, c);
  }
  const bool inside_envelope = upper <= hi && lower >= lo;
  for (size_t i = 0; !inside_envelope && !out_of_bounds && i < refl.check_rows.size(); ++i) {
    const float s = refl.check_rows[i].dot(sigma);
    if (s < lo || s > hi) out_of_bounds = true;
  }
  if (out_of_bounds && refl.bounded) {
    sigma = refl.bounded(refl.model, rho.cast<double>()).cast<float>();
    r.bounded = true;
  }
  for (int k = 0; k < 3; ++k) {
    r.rho[k] = rho[k];
    r.sigma[k] = std::isfinite(sigma[k]) ? sigma[k] : 0.0f;
  }
}

bool ExtractHighlight(const std::vector<Eigen::Vector3f>& dirs, int lights, const ReflectanceStep& refl,
                      const PixelSamples& ps, const PixelResult& r, float floor, SpecularCandidate& out) {
  const Eigen::Vector3f n(r.n[0], r.n[1], r.n[2]);
  int best = -1;
  float best_v = 0.0f;
  float best_cos = 0.0f;
  bool clipped = false;
  for (int j = 0; j < lights; ++j) {
    if (ps.unusable[j]) continue;
    const float c = n.dot(dirs[static_cast<size_t>(j)]);
    if (c < 0.1f) continue;  // eq. (15) divides by cos θ_l: grazing lights only add noise
    // A clipped sample's true ρ′ is unknown and at least what was read, so it may be the real
    // j* even when another light reads higher: the pixel's highlight is censored, and keeping
    // it (with the wrong light, or a truncated value) would bias the lobe low near its peak.
    // (Measured on the simulated 1000×800 painting: skipping only a clipped j*, the old rule,
    // moves γ by −0.7 % and β by +0.9 %; small because j* is nearly always the clipped light.)
    clipped = clipped || ps.saturated[j];
    const float v = ps.mean[j] / c;
    if (best < 0 || v > best_v) {
      best = j;
      best_v = v;
      best_cos = c;
    }
  }
  if (best < 0 || clipped) return false;
  const Eigen::Vector3f sigma(r.sigma[0], r.sigma[1], r.sigma[2]);
  const Eigen::Vector3f rho_d = refl.h * sigma;  // eq. (14)
  Eigen::Vector3d rho_s;
  for (int k = 0; k < 3; ++k) rho_s(k) = ps.f[best][k] / best_cos - rho_d(k);  // eq. (16)
  if (!rho_s.allFinite()) return false;
  // `floor` only drops samples that are negative beyond it (ρ′ well under the diffuse
  // prediction: a shadow or a wrong normal, not a highlight).  Faint positive samples must
  // stay: the fit's reliability test is the MEDIAN of each φ bin (ResampleEvenly), and
  // dropping the faint majority here leaves only the noise peaks of far-tail bins, so they
  // pass that test (with smoothed normals this widened γ 0.065 → 0.095 rad on the simulated
  // 1000×800 painting; with unsmoothed ones it changes γ, β by < 0.1 %).
  if (rho_s.mean() < -static_cast<double>(floor)) return false;
  out.light = best;
  out.rho_s = rho_s;
  // The lamp direction of this pixel's tile (near lamps vary over the canvas).
  out.light_direction = dirs[static_cast<size_t>(best)].normalized();
  return true;
}

}  // namespace impasto::estimator
