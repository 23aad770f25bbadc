#include "render/render.h"

#include <algorithm>
#include <atomic>
#include <bit>
#include <cfloat>
#include <cstdint>
#include <cmath>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include "render/reflection.h"

namespace impasto::render {

namespace {

struct PreparedLight {
  const Light* light = nullptr;
  LampOperators ops;  // fast path: M_j and e_j (response.h)
  Eigen::Vector3d k;  // spectral path: per-channel normalisation k_i
  // A distant lamp seen by an orthographic camera: l, v and so q and θ_q are the same at
  // every pixel, and F(θ_q, n) is evaluated once.
  bool fixed_bisector = false;
  Eigen::Vector3d bisector = Eigen::Vector3d::UnitZ();
  double cos_theta_q = 1.0;
  double fresnel = 0.0;
};

struct Prepared {
  std::vector<PreparedLight> lights;
  LampOperators ambient_ops;  // fast path, scaled by the ambient level
  Eigen::Vector3d ambient_k = Eigen::Vector3d::Zero();
  const Ambient* ambient = nullptr;
  bool has_lobe = false;
  double gamma_rad = 0.0, beta = 0.0, index = 1.45;
};

// A facet tilted from the canvas plane sees the part of the uniform ambient hemisphere above
// its own horizon: view factor (1 + n_z)/2 (the simulator uses the same, sim/simulate.cpp).
double AmbientViewFactor(const Eigen::Vector3d& n) { return 0.5 * (1.0 + n.z()); }

// Fast path: Σ_j I_j (cos θ_l · M_j σ + s_j · e_j) + a · M_A σ, with s_j the specular factor
// of eq. (10).  M_j σ is exact by linearity of eqs (5) and (19) in σ and E.
Eigen::Vector3d ShadeFast(const Prepared& p, const SurfaceSample& s, const Eigen::Vector3d& point,
                          const Eigen::Vector3d& v) {
  const Eigen::Vector3d n = s.normal.cast<double>();
  const Eigen::Vector3d sigma(s.sigma[0], s.sigma[1], s.sigma[2]);
  Eigen::Vector3d out = Eigen::Vector3d::Zero();
  if (!(n.dot(v) > 0.0)) return out;  // the viewer sees this texel's back: black (§6)
  if (p.ambient) out += AmbientViewFactor(n) * (p.ambient_ops.diffuse * sigma);
  const double cos_v = n.dot(v);
  for (const PreparedLight& pl : p.lights) {
    Eigen::Vector3d l;
    double falloff = 0.0;
    LightAt(*pl.light, point, &l, &falloff);
    const double cos_l = n.dot(l);
    if (!(cos_l > 0.0)) continue;  // self-shadow, n·l ≤ 0 (§6)
    Eigen::Vector3d c = cos_l * (pl.ops.diffuse * sigma);
    if (p.has_lobe) {
      double spec = 0.0;
      if (pl.fixed_bisector) {
        TsGeometry g;
        g.cos_theta_l = cos_l;
        g.cos_theta_v = cos_v;
        g.cos_phi = std::clamp(n.dot(pl.bisector), -1.0, 1.0);
        g.phi_rad = AcosUnitInterval(g.cos_phi);
        g.cos_theta_q = pl.cos_theta_q;
        g.lit_and_visible = true;
        spec = TsSpecularFactorWithFresnel(g, p.gamma_rad, p.beta, pl.fresnel);
      } else {
        const TsGeometry g = ComputeTsGeometryFast(n, l, v);
        spec = TsSpecularFactor(g, p.gamma_rad, p.beta, p.index);
      }
      c += spec * pl.ops.specular;
    }
    out += falloff * c;
  }
  return out;
}

// Spectral path: S(λ) from eq. (5), Y_j(λ) from eq. (10), then Σ_λ Y_j c_i Δλ per lamp, all
// 61 samples, geometry by the reference ComputeTsGeometry.
Eigen::Vector3d ShadeSpectral(const Prepared& p, const Material& m, const ResponseSet& r,
                              const SurfaceSample& s, const Eigen::Vector3d& point,
                              const Eigen::Vector3d& v) {
  const Eigen::Vector3d n = s.normal.cast<double>();
  Eigen::Vector3d out = Eigen::Vector3d::Zero();
  if (!(n.dot(v) > 0.0)) return out;
  constexpr int kN = spectral::kNumSamples;
  double refl[kN];
  for (int w = 0; w < kN; ++w) {
    refl[w] = s.sigma[0] * m.basis[0][w] + s.sigma[1] * m.basis[1][w] + s.sigma[2] * m.basis[2][w];
  }
  auto integrate = [&](const double* y, const Eigen::Vector3d& k) {
    Eigen::Vector3d o;
    for (int i = 0; i < 3; ++i) {
      double acc = 0.0;
      for (int w = 0; w < kN; ++w) acc += y[w] * r.curves[i][w];
      o[i] = k[i] * acc * spectral::kStepNm;
    }
    return o;
  };
  double y[kN];
  if (p.ambient) {
    const double vf = AmbientViewFactor(n);
    for (int w = 0; w < kN; ++w) y[w] = vf * p.ambient->level * refl[w] * p.ambient->spd[w];
    out += integrate(y, p.ambient_k);
  }
  for (const PreparedLight& pl : p.lights) {
    Eigen::Vector3d l;
    double falloff = 0.0;
    LightAt(*pl.light, point, &l, &falloff);
    const TsGeometry g = ComputeTsGeometry(n, l, v);
    const double lambert = LambertFactor(g);
    if (lambert <= 0.0) continue;
    const double spec = p.has_lobe ? TsSpecularFactor(g, p.gamma_rad, p.beta, p.index) : 0.0;
    for (int w = 0; w < kN; ++w) y[w] = falloff * (lambert * refl[w] + spec) * pl.light->spd[w];
    out += integrate(y, pl.k);
  }
  return out;
}

Prepared Prepare(const Material& m, const Lighting& lighting, const ResponseSet& r,
                 const Camera& camera) {
  Prepared p;
  for (const Light& light : lighting.lights) {
    PreparedLight pl;
    pl.light = &light;
    pl.ops = MakeLampOperators(r, light.spd, m.basis);
    pl.k = LampNormalisation(r, light.spd);
    const Eigen::Vector3d v = camera.ToViewer(Eigen::Vector3d::Zero());
    const Eigen::Vector3d h = light.direction + v;
    if (camera.orthographic() && light.kind == LightKind::kDirectional && h.norm() > 1e-9) {
      pl.fixed_bisector = true;
      pl.bisector = h.normalized();
      pl.cos_theta_q = std::clamp(pl.bisector.dot(light.direction), 0.0, 1.0);
      pl.fresnel = FresnelDielectric(pl.cos_theta_q, m.lobe.refractive_index);
    }
    p.lights.push_back(pl);
  }
  if (lighting.ambient.level > 0.0) {
    p.ambient = &lighting.ambient;
    p.ambient_ops = MakeLampOperators(r, lighting.ambient.spd, m.basis);
    p.ambient_ops.diffuse *= lighting.ambient.level;
    p.ambient_k = LampNormalisation(r, lighting.ambient.spd);
  }
  p.has_lobe = m.lobe.present && m.lobe.gamma_rad > 0.0 && m.lobe.beta > 0.0;
  p.gamma_rad = m.lobe.gamma_rad;
  p.beta = m.lobe.beta;
  p.index = m.lobe.refractive_index;
  return p;
}

// ---- The orthographic fast path: distant lamps, one sample per pixel. ----
// An orthographic ray's canvas point depends on the column alone for u and on the row alone
// for v, so the hit test and the bilinear taps are computed once per column and once per
// row (with the same Intersect and Canvas::Taps the general path uses, so the two agree
// exactly), and a row is shaded in two tight passes: gather the texels into arrays, then
// evaluate eq. (10) through the per-lamp operators with every lamp constant hoisted.  With
// v = (0, 0, 1) fixed and every lamp distant, l, q, θ_q and F(θ_q, n) are constants.
struct ColumnTap {
  Canvas::AxisTaps taps;
  bool hit = false;
};

bool OrthoKernelApplies(const Prepared& p, const Camera& camera, const RenderOptions& options) {
  if (options.path != RenderPath::kFast || options.supersample != 1 || !camera.orthographic()) {
    return false;
  }
  for (const PreparedLight& pl : p.lights) {
    if (!pl.fixed_bisector) return false;
  }
  return true;
}

// Per-row scratch: the sampled surface and the running output, structure of arrays in
// double so the shading loops below stream over contiguous arrays (GCC vectorises the
// ambient and store passes; the per-lamp pass stays scalar, see docs/renderer.md).
struct RowScratch {
  std::vector<double> nx, ny, nz, s0, s1, s2, seen, o0, o1, o2;
  explicit RowScratch(int w)
      : nx(w), ny(w), nz(w, 1.0), s0(w), s1(w), s2(w), seen(w), o0(w), o1(w), o2(w) {}
};

// Canvas::Sample for every pixel of one row, same float operations in the same order.
// seen = 1 where a valid texel contributes and the normal faces the viewer (n·v = N.Z > 0),
// else 0 with N.Z = 1 so the shading's 1 / cos θ_v stays finite.
void GatherRow(const Canvas& canvas, const Canvas::AxisTaps& ty, const ColumnTap* cols, int w,
               RowScratch* r) {
  const float ay = ty.frac;
  for (int x = 0; x < w; ++x) {
    r->seen[x] = 0.0;
    r->nz[x] = 1.0;
    if (!cols[x].hit) continue;
    const float ax = cols[x].taps.frac;
    const float* t00 = canvas.texel(cols[x].taps.i0, ty.i0);
    const float* t10 = canvas.texel(cols[x].taps.i1, ty.i0);
    const float* t01 = canvas.texel(cols[x].taps.i0, ty.i1);
    const float* t11 = canvas.texel(cols[x].taps.i1, ty.i1);
    const float w00 = (1 - ax) * (1 - ay) * t00[6], w10 = ax * (1 - ay) * t10[6];
    const float w01 = (1 - ax) * ay * t01[6], w11 = ax * ay * t11[6];
    const float wsum = w00 + w10 + w01 + w11;
    if (!(wsum > 1e-6f)) continue;
    float q[6];
    for (int k = 0; k < 6; ++k) q[k] = w00 * t00[k] + w10 * t10[k] + w01 * t01[k] + w11 * t11[k];
    const float len = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2]);
    if (!(len > 1e-6f * wsum)) continue;
    const float inv = 1.0f / wsum;
    const float nz = q[2] / len;
    if (!(nz > 0.0f)) continue;  // the texel's back faces the viewer: black (§6)
    r->nx[x] = q[0] / len;
    r->ny[x] = q[1] / len;
    r->nz[x] = nz;
    r->s0[x] = q[3] * inv;
    r->s1[x] = q[4] * inv;
    r->s2[x] = q[5] * inv;
    r->seen[x] = 1.0;
  }
}

// e^x for x in [−100, 0], branch-free (no libm call in the row loop): x = k ln2 + r with |r| ≤ ln2/2
// (Cody–Waite split of ln 2 into a 32-bit head and its tail), e^r by its Taylor series to r¹¹
// (remainder ≤ 0.347¹²/12! < 1e-14 relative), 2^k built in the exponent field.  k ≥ −145,
// so 2^k is a normal double.
inline double ExpNonPositive(double x) {
  constexpr double kLog2e = 1.4426950408889634074;
  constexpr double kLn2Hi = 0.693145751953125;          // 22 significant bits
  constexpr double kLn2Lo = 1.42860682030941723212e-6;  // ln 2 − kLn2Hi
  constexpr double kShifter = 6755399441055744.0;       // 1.5 · 2^52: rounds to an integer
  const double kd = x * kLog2e + kShifter;
  const double k = kd - kShifter;
  const double r = (x - k * kLn2Hi) - k * kLn2Lo;
  double p = 1.0 / 39916800.0;  // 1/11!
  p = p * r + 1.0 / 3628800.0;
  p = p * r + 1.0 / 362880.0;
  p = p * r + 1.0 / 40320.0;
  p = p * r + 1.0 / 5040.0;
  p = p * r + 1.0 / 720.0;
  p = p * r + 1.0 / 120.0;
  p = p * r + 1.0 / 24.0;
  p = p * r + 1.0 / 6.0;
  p = p * r + 0.5;
  p = p * r + 1.0;
  p = p * r + 1.0;
  // The low bits of kd hold k in two's complement; add the bias and move it to the exponent.
  const uint64_t bits = (std::bit_cast<uint64_t>(kd) + 1023u) << 52;
  return p * std::bit_cast<double>(bits);
}

// ShadeFast with v = (0, 0, 1) and fixed bisectors, for one row, a lamp at a time; pixels
// with seen = 0 stay exactly 0.
void ShadeRowOrtho(const Prepared& p, RowScratch* r, int w, float* row, bool* bad) {
  double* o0 = r->o0.data();
  double* o1 = r->o1.data();
  double* o2 = r->o2.data();
  const double* nx = r->nx.data();
  const double* ny = r->ny.data();
  const double* nz = r->nz.data();
  const double* s0 = r->s0.data();
  const double* s1 = r->s1.data();
  const double* s2 = r->s2.data();
  const double* seen = r->seen.data();
  {
    const Eigen::Matrix3d& a = p.ambient_ops.diffuse;
    const double on = p.ambient ? 1.0 : 0.0;
    for (int x = 0; x < w; ++x) {
      const double vf = on * seen[x] * 0.5 * (1.0 + nz[x]);  // AmbientViewFactor
      o0[x] = vf * (a(0, 0) * s0[x] + a(0, 1) * s1[x] + a(0, 2) * s2[x]);
      o1[x] = vf * (a(1, 0) * s0[x] + a(1, 1) * s1[x] + a(1, 2) * s2[x]);
      o2[x] = vf * (a(2, 0) * s0[x] + a(2, 1) * s1[x] + a(2, 2) * s2[x]);
    }
  }
  const double inv_gamma2 = p.has_lobe ? kLn2 / (p.gamma_rad * p.gamma_rad) : 0.0;
  for (const PreparedLight& pl : p.lights) {
    const double lx = pl.light->direction.x(), ly = pl.light->direction.y(),
                 lz = pl.light->direction.z();
    const double qx = pl.bisector.x(), qy = pl.bisector.y(), qz = pl.bisector.z();
    const Eigen::Matrix3d& m = pl.ops.diffuse;
    const double falloff = pl.light->intensity;
    // TsSpecularFactorWithFresnel's constants; G = 0 when cos θ_q ≤ 1e-12 (eq. 13 guard).
    const bool lobe = p.has_lobe && pl.cos_theta_q > 1e-12;
    const double beta_f = lobe ? p.beta * pl.fresnel : 0.0;
    const double two_over_cq = lobe ? 2.0 / pl.cos_theta_q : 0.0;
    const double e0 = pl.ops.specular[0], e1 = pl.ops.specular[1], e2 = pl.ops.specular[2];
    for (int x = 0; x < w; ++x) {
      const double cos_l = nx[x] * lx + ny[x] * ly + nz[x] * lz;
      const double cos_v = nz[x];
      // Selects instead of branches: the lamp's terms are computed for every pixel and masked.
      const double lit = (seen[x] > 0.0) & (cos_l > 0.0) ? falloff : 0.0;  // self-shadow (§6)
      double cos_phi = nx[x] * qx + ny[x] * qy + nz[x] * qz;
      cos_phi = cos_phi < -1.0 ? -1.0 : (cos_phi > 1.0 ? 1.0 : cos_phi);
      const double phi = AcosUnitInterval(cos_phi);
      const double exponent = inv_gamma2 * phi * phi;
      const double d_all = ExpNonPositive(exponent < 100.0 ? -exponent : -100.0);
      const double d = exponent <= 100.0 ? d_all : 0.0;
      const double k = two_over_cq * cos_phi;
      const double kv = k * cos_v, kl = k * cos_l;
      double g = kv < kl ? kv : kl;
      g = g < 1.0 ? g : 1.0;
      g = g > 0.0 ? g : 0.0;
      const double spec = beta_f * d * g / cos_v;
      const double fl = lit * cos_l, fs = lit * spec;
      o0[x] += fl * (m(0, 0) * s0[x] + m(0, 1) * s1[x] + m(0, 2) * s2[x]) + fs * e0;
      o1[x] += fl * (m(1, 0) * s0[x] + m(1, 1) * s1[x] + m(1, 2) * s2[x]) + fs * e1;
      o2[x] += fl * (m(2, 0) * s0[x] + m(2, 1) * s1[x] + m(2, 2) * s2[x]) + fs * e2;
    }
  }
  bool any_bad = false;
  for (int x = 0; x < w; ++x) {
    const float c0 = static_cast<float>(o0[x]), c1 = static_cast<float>(o1[x]),
                c2 = static_cast<float>(o2[x]);
    row[3 * x + 0] = c0;
    row[3 * x + 1] = c1;
    row[3 * x + 2] = c2;
    // NaN fails every comparison; ±Inf exceeds FLT_MAX.
    any_bad |= !(std::abs(c0) <= FLT_MAX) | !(std::abs(c1) <= FLT_MAX) | !(std::abs(c2) <= FLT_MAX);
  }
  *bad |= any_bad;
}

}  // namespace

Material MaterialFromArchive(const archive::Archive& archive) {
  return Material{archive.basis, archive.specular};
}

Eigen::Vector3d SceneWhite(const Lighting& lighting, const ResponseSet& response) {
  // The perfect diffuser at normal incidence: each lamp contributes I_j k_j Σ E_j c Δλ.
  std::array<spectral::Spectrum, 3> unit_basis;
  unit_basis[0] = spectral::Spectrum::Constant(1.0);
  Eigen::Vector3d white = Eigen::Vector3d::Zero();
  for (const Light& light : lighting.lights) {
    white += light.intensity * MakeLampOperators(response, light.spd, unit_basis).specular;
  }
  if (lighting.ambient.level > 0.0) {
    white += lighting.ambient.level *
             MakeLampOperators(response, lighting.ambient.spd, unit_basis).specular;
  }
  return white;
}

Status RenderInto(const Canvas& canvas, const Material& material, const Lighting& lighting,
                  const Camera& camera, const ResponseSet& response, const RenderOptions& options,
                  imaging::ImageF* image) {
  if (options.supersample < 1 || options.supersample > 8) {
    return MakeError(ErrorCode::kOutOfRange, "supersampling must be 1..8 per axis",
                     "--supersample");
  }
  if (material.lobe.present &&
      (!std::isfinite(material.lobe.gamma_rad) || !std::isfinite(material.lobe.beta) ||
       material.lobe.gamma_rad < 0 || material.lobe.beta < 0 ||
       !(material.lobe.refractive_index >= 1.0))) {
    return MakeError(ErrorCode::kOutOfRange, "specular lobe needs gamma >= 0, beta >= 0, n >= 1",
                     "archive specular");
  }
  for (const auto& b : material.basis) {
    if (!b.AllFinite()) return MakeError(ErrorCode::kOutOfRange, "NaN/Inf", "archive basis");
  }
  const Prepared prep = Prepare(material, lighting, response, camera);
  const int w = camera.width_px(), h = camera.height_px(), ss = options.supersample;
  // Every pixel is written below, so a frame of the right shape is reused as it is.
  if (image->width() != w || image->height() != h || image->channels() != 3) {
    *image = imaging::ImageF(w, h, 3, 0.0f);
  }
  imaging::ImageF& out = *image;
  std::atomic<bool> non_finite{false};
  const double inv_samples = 1.0 / (ss * ss);

  auto rows = [&](const tbb::blocked_range<int>& range) {
    bool bad = false;
    for (int y = range.begin(); y < range.end(); ++y) {
      float* row = out.row(y);
      for (int x = 0; x < w; ++x) {
        Eigen::Vector3d acc = Eigen::Vector3d::Zero();
        for (int sy = 0; sy < ss; ++sy) {
          for (int sx = 0; sx < ss; ++sx) {
            const Ray ray = camera.Generate(x + (sx + 0.5) / ss, y + (sy + 0.5) / ss);
            Hit hit;
            SurfaceSample s;
            if (!canvas.Intersect(ray, &hit) || !canvas.Sample(hit.u, hit.v, &s)) continue;
            const Eigen::Vector3d v = camera.ToViewer(hit.point_mm);
            acc += options.path == RenderPath::kFast
                       ? ShadeFast(prep, s, hit.point_mm, v)
                       : ShadeSpectral(prep, material, response, s, hit.point_mm, v);
          }
        }
        acc *= inv_samples;
        for (int c = 0; c < 3; ++c) {
          row[3 * x + c] = static_cast<float>(acc[c]);
          bad |= !std::isfinite(row[3 * x + c]);
        }
      }
    }
    if (bad) non_finite = true;
  };
  // The orthographic kernel: per-column taps once for the frame, per-row taps once per row.
  const bool ortho_kernel = OrthoKernelApplies(prep, camera, options);
  std::vector<ColumnTap> cols;
  if (ortho_kernel) {
    cols.resize(static_cast<size_t>(w));
    for (int x = 0; x < w; ++x) {
      Hit hit;
      ColumnTap& c = cols[static_cast<size_t>(x)];
      c.hit = canvas.Intersect(camera.Generate(x + 0.5, 0.5 * h), &hit);
      if (c.hit) c.taps = canvas.TapsU(hit.u);
    }
  }
  auto ortho_rows = [&](const tbb::blocked_range<int>& range) {
    RowScratch scratch(w);
    bool bad = false;
    for (int y = range.begin(); y < range.end(); ++y) {
      Hit hit;
      float* row = out.row(y);
      if (!canvas.Intersect(camera.Generate(0.5 * w, y + 0.5), &hit)) {
        std::fill(row, row + 3 * static_cast<size_t>(w), 0.0f);
        continue;
      }
      GatherRow(canvas, canvas.TapsV(hit.v), cols.data(), w, &scratch);
      ShadeRowOrtho(prep, &scratch, w, row, &bad);
    }
    if (bad) non_finite = true;
  };
  auto run = [&](const tbb::blocked_range<int>& range) {
    if (ortho_kernel) {
      ortho_rows(range);
    } else {
      rows(range);
    }
  };
  if (options.threads > 0) {
    tbb::task_arena arena(options.threads);
    arena.execute([&] { tbb::parallel_for(tbb::blocked_range<int>(0, h, 4), run); });
  } else {
    tbb::parallel_for(tbb::blocked_range<int>(0, h, 4), run);
  }
  if (non_finite) {
    return MakeError(ErrorCode::kNumerical,
                     "the render produced NaN/Inf (lamp intensities or lobe too large?)",
                     "render");
  }
  return OkStatus();
}

Result<imaging::ImageF> Render(const Canvas& canvas, const Material& material,
                               const Lighting& lighting, const Camera& camera,
                               const ResponseSet& response, const RenderOptions& options) {
  imaging::ImageF out;
  IMPASTO_RETURN_IF_ERROR(RenderInto(canvas, material, lighting, camera, response, options, &out));
  return out;
}

}  // namespace impasto::render
