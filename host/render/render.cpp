#include "render/render.h"

#include <algorithm>
#include <atomic>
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

Result<imaging::ImageF> Render(const Canvas& canvas, const Material& material,
                               const Lighting& lighting, const Camera& camera,
                               const ResponseSet& response, const RenderOptions& options) {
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
  imaging::ImageF out(w, h, 3, 0.0f);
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
  if (options.threads > 0) {
    tbb::task_arena arena(options.threads);
    arena.execute([&] { tbb::parallel_for(tbb::blocked_range<int>(0, h, 4), rows); });
  } else {
    tbb::parallel_for(tbb::blocked_range<int>(0, h, 4), rows);
  }
  if (non_finite) {
    return MakeError(ErrorCode::kNumerical,
                     "the render produced NaN/Inf (lamp intensities or lobe too large?)",
                     "render");
  }
  return out;
}

}  // namespace impasto::render
