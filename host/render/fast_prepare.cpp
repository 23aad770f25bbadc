#include "render/fast_prepare.h"

#include <algorithm>
#include <array>

#include "render/reflection.h"

namespace impasto::render::fast {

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

bool OrthoKernelApplies(const Prepared& p, const Camera& camera, const RenderOptions& options,
                        const FrameOutput& output) {
  if (output.kernel == RowKernel::kPerPixel || options.path != RenderPath::kFast ||
      options.supersample != 1 || !camera.orthographic()) {
    return false;
  }
  for (const PreparedLight& pl : p.lights) {
    if (!pl.fixed_bisector) return false;
  }
  return true;
}

bool ViewKernelApplies(const Prepared& p, const Camera& camera, const RenderOptions& options,
                       const FrameOutput& output) {
  if (output.kernel == RowKernel::kPerPixel || options.path != RenderPath::kFast ||
      options.supersample != 1 || camera.orthographic()) {
    return false;
  }
  for (const PreparedLight& pl : p.lights) {
    if (pl.light->kind != LightKind::kDirectional) return false;
  }
  return true;
}

namespace {

std::array<double, 9> RowMajor(const Eigen::Matrix3d& m) {
  return {m(0, 0), m(0, 1), m(0, 2), m(1, 0), m(1, 1), m(1, 2), m(2, 0), m(2, 1), m(2, 2)};
}

}  // namespace

OrthoShading MakeOrthoShading(const Prepared& p, const Eigen::Matrix3d& out) {
  OrthoShading s;
  if (p.ambient) s.ambient = RowMajor(out * p.ambient_ops.diffuse);
  s.ln2_over_gamma2 = p.has_lobe ? kLn2 / (p.gamma_rad * p.gamma_rad) : 0.0;
  for (const PreparedLight& pl : p.lights) {
    OrthoLamp l;
    l.lx = pl.light->direction.x();
    l.ly = pl.light->direction.y();
    l.lz = pl.light->direction.z();
    l.qx = pl.bisector.x();
    l.qy = pl.bisector.y();
    l.qz = pl.bisector.z();
    l.intensity = pl.light->intensity;
    // TsSpecularFactorWithFresnel's constants; G = 0 when cos θ_q ≤ 1e-12 (eq. 13 guard).
    const bool lobe = p.has_lobe && pl.cos_theta_q > 1e-12;
    l.beta_fresnel = lobe ? p.beta * pl.fresnel : 0.0;
    l.two_over_cos_q = lobe ? 2.0 / pl.cos_theta_q : 0.0;
    l.diffuse = RowMajor(out * pl.ops.diffuse);
    const Eigen::Vector3d e = out * pl.ops.specular;
    l.specular = {e[0], e[1], e[2]};
    s.lamps.push_back(l);
  }
  return s;
}

ViewShading MakeViewShading(const Prepared& p, const Eigen::Matrix3d& out) {
  ViewShading s;
  if (p.ambient) s.ambient = RowMajor(out * p.ambient_ops.diffuse);
  s.ln2_over_gamma2 = p.has_lobe ? kLn2 / (p.gamma_rad * p.gamma_rad) : 0.0;
  s.beta = p.has_lobe ? p.beta : 0.0;
  s.refractive_index = p.index;
  for (const PreparedLight& pl : p.lights) {
    ViewLamp l;
    l.lx = pl.light->direction.x();
    l.ly = pl.light->direction.y();
    l.lz = pl.light->direction.z();
    l.intensity = pl.light->intensity;
    l.diffuse = RowMajor(out * pl.ops.diffuse);
    const Eigen::Vector3d e = out * pl.ops.specular;
    l.specular = {e[0], e[1], e[2]};
    s.lamps.push_back(l);
  }
  return s;
}

}  // namespace impasto::render::fast
