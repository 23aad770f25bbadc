#include "render/render.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <type_traits>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include "render/fast_encode.h"
#include "render/fast_ortho.h"
#include "render/fast_prepare.h"
#include "render/fast_render.h"
#include "render/fast_view.h"
#include "render/reflection.h"

namespace impasto::render {

namespace {

using fast::Prepared;
using fast::PreparedLight;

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

// The row's sums to the frame's pixels; false on NaN/Inf.
bool StoreRow(const fast::OrthoRow& r, const fast::SrgbTable*, float* out) {
  return fast::StoreRowFloat(r.o0.data(), r.o1.data(), r.o2.data(), r.width, out);
}
bool StoreRow(const fast::OrthoRow& r, const fast::SrgbTable* table, uint8_t* out) {
  return fast::StoreRowU8(r.o0.data(), r.o1.data(), r.o2.data(), r.width, table, out);
}
bool StoreRow(const fast::OrthoRow& r, const fast::SrgbTable* table, uint16_t* out) {
  return fast::StoreRowU16(r.o0.data(), r.o1.data(), r.o2.data(), r.width, table, out);
}

Status ValidateMaterial(const Material& material, const RenderOptions& options) {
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
  return OkStatus();
}

template <typename T>
Status RenderRows(const Canvas& canvas, const Material& material, const Lighting& lighting,
                  const Camera& camera, const ResponseSet& response, const RenderOptions& options,
                  const FrameOutput& output, imaging::Image<T>* image) {
  IMPASTO_RETURN_IF_ERROR(ValidateMaterial(material, options));
  if (!output.matrix.allFinite()) {
    return MakeError(ErrorCode::kOutOfRange, "NaN/Inf in the output matrix", "render output");
  }
  const Prepared prep = fast::Prepare(material, lighting, response, camera);
  const int w = camera.width_px(), h = camera.height_px(), ss = options.supersample;
  // Every pixel is written below, so a frame of the right shape is reused as it is.
  if (image->width() != w || image->height() != h || image->channels() != 3) {
    *image = imaging::Image<T>(w, h, 3);
  }
  const fast::SrgbTable* table =
      std::is_integral_v<T> && output.srgb_transfer ? &fast::GetSrgbTable() : nullptr;
  const Eigen::Matrix3d& out_m = output.matrix;
  std::atomic<bool> non_finite{false};
  const double inv_samples = 1.0 / (ss * ss);

  auto rows = [&](const tbb::blocked_range<int>& range) {
    fast::OrthoRow scratch(w);
    bool ok = true;
    for (int y = range.begin(); y < range.end(); ++y) {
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
        // P · acc is exact for P = I (1·a + 0·b + 0·c), so RenderInto's floats are unchanged.
        const Eigen::Vector3d o = out_m * (acc * inv_samples);
        scratch.o0[x] = o[0];
        scratch.o1[x] = o[1];
        scratch.o2[x] = o[2];
      }
      ok &= StoreRow(scratch, table, image->row(y));
    }
    if (!ok) non_finite = true;
  };
  // The orthographic kernel: per-column taps once for the frame, per-row taps once per row.
  const bool ortho_kernel = fast::OrthoKernelApplies(prep, camera, options, output);
  std::vector<fast::ColumnTap> cols;
  fast::OrthoShading shading;
  if (ortho_kernel) {
    shading = fast::MakeOrthoShading(prep, out_m);
    cols.resize(static_cast<size_t>(w));
    for (int x = 0; x < w; ++x) {
      Hit hit;
      fast::ColumnTap& c = cols[static_cast<size_t>(x)];
      c.hit = canvas.Intersect(camera.Generate(x + 0.5, 0.5 * h), &hit);
      if (c.hit) c.taps = canvas.TapsU(hit.u);
    }
  }
  auto ortho_rows = [&](const tbb::blocked_range<int>& range) {
    fast::OrthoRow scratch(w);
    bool ok = true;
    for (int y = range.begin(); y < range.end(); ++y) {
      Hit hit;
      if (canvas.Intersect(camera.Generate(0.5 * w, y + 0.5), &hit)) {
        fast::GatherRow(canvas, canvas.TapsV(hit.v), cols.data(), &scratch);
        fast::ShadeRow(shading, &scratch);
      } else {
        std::fill(scratch.o0.begin(), scratch.o0.end(), 0.0);
        std::fill(scratch.o1.begin(), scratch.o1.end(), 0.0);
        std::fill(scratch.o2.begin(), scratch.o2.end(), 0.0);
      }
      ok &= StoreRow(scratch, table, image->row(y));
    }
    if (!ok) non_finite = true;
  };
  const bool view_kernel = !ortho_kernel && fast::ViewKernelApplies(prep, camera, options, output);
  fast::ViewShading view_shading;
  if (view_kernel) view_shading = fast::MakeViewShading(prep, out_m);
  auto view_rows = [&](const tbb::blocked_range<int>& range) {
    fast::ViewRow scratch(w);
    bool ok = true;
    for (int y = range.begin(); y < range.end(); ++y) {
      fast::PrepareViewRow(canvas, camera, y, &scratch);
      fast::ShadeViewRow(view_shading, &scratch);
      ok &= StoreRow(scratch.surface, table, image->row(y));
    }
    if (!ok) non_finite = true;
  };
  auto run = [&](const tbb::blocked_range<int>& range) {
    if (ortho_kernel) {
      ortho_rows(range);
    } else if (view_kernel) {
      view_rows(range);
    } else {
      rows(range);
    }
  };
  // Bands of ≥ 8 rows: the kernel's 2 texel rows (2 × 61 KB at 1920 texels) are then reused
  // by the ~4 output rows that fall between them at 2× upsampling while still in L2.
  const tbb::blocked_range<int> all(0, h, 8);
  if (options.threads > 0) {
    tbb::task_arena arena(options.threads);
    arena.execute([&] { tbb::parallel_for(all, run); });
  } else {
    tbb::parallel_for(all, run);
  }
  if (non_finite) {
    return MakeError(ErrorCode::kNumerical,
                     "the render produced NaN/Inf (lamp intensities or lobe too large?)",
                     "render");
  }
  return OkStatus();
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
  return RenderRows(canvas, material, lighting, camera, response, options, FrameOutput{}, image);
}

Status RenderFrameInto(const Canvas& canvas, const Material& material, const Lighting& lighting,
                       const Camera& camera, const ResponseSet& response,
                       const RenderOptions& options, const FrameOutput& output,
                       imaging::ImageF* frame) {
  return RenderRows(canvas, material, lighting, camera, response, options, output, frame);
}

Status RenderFrameInto(const Canvas& canvas, const Material& material, const Lighting& lighting,
                       const Camera& camera, const ResponseSet& response,
                       const RenderOptions& options, const FrameOutput& output,
                       imaging::ImageU8* frame) {
  return RenderRows(canvas, material, lighting, camera, response, options, output, frame);
}

Status RenderFrameInto(const Canvas& canvas, const Material& material, const Lighting& lighting,
                       const Camera& camera, const ResponseSet& response,
                       const RenderOptions& options, const FrameOutput& output,
                       imaging::ImageU16* frame) {
  return RenderRows(canvas, material, lighting, camera, response, options, output, frame);
}

Result<imaging::ImageF> Render(const Canvas& canvas, const Material& material,
                               const Lighting& lighting, const Camera& camera,
                               const ResponseSet& response, const RenderOptions& options) {
  imaging::ImageF out;
  IMPASTO_RETURN_IF_ERROR(RenderInto(canvas, material, lighting, camera, response, options, &out));
  return out;
}

}  // namespace impasto::render
