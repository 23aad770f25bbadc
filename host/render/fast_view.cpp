#include "render/fast_view.h"

#include <algorithm>
#include <cmath>

#include "render/fast_math.h"
#include "render/fast_simd.h"
#include "render/reflection.h"

namespace impasto::render::fast {

namespace {

// Eq. (12), FresnelDielectric (reflection.h) as selects: the same operations, with the
// g² ≤ 0 case (n < 1, not a varnish) chosen after the fact instead of returned early.
IMPASTO_CLONE_INLINE double Fresnel(double c, double index) {
  const double g2 = index * index + c * c - 1.0;
  const double g = std::sqrt(Max(g2, 0.0));
  const double gm = g - c, gp = g + c;
  const double a = c * gp - 1.0, b = c * gm + 1.0;
  const double f = 0.5 * (gm * gm) / (gp * gp) * (1.0 + (a * a) / (b * b));
  return g2 <= 0.0 ? 1.0 : f;
}

// One tile: n·v and the ambient term first, then each lamp with its per-pixel bisector
// (ComputeTsGeometryFast and TsSpecularFactor of reflection.h, as selects).  Pointers as
// __restrict parameters: GCC honours restrict there, not on locals, and without it gives up
// on the alias checks of this many arrays.
IMPASTO_WIDE_LOOPS
void ShadeViewTile(const ViewShading& shading, const float* __restrict nx,
                   const float* __restrict ny, const float* __restrict nz,
                   const float* __restrict s0, const float* __restrict s1,
                   const float* __restrict s2, const float* __restrict seen,
                   const double* __restrict vx, const double* __restrict vy,
                   const double* __restrict vz, int n, double* __restrict o0,
                   double* __restrict o1, double* __restrict o2) {
  alignas(64) double vis[kTile], cos_v[kTile], inv_cos_v[kTile];
  const std::array<double, 9> a = shading.ambient;
  for (int x = 0; x < n; ++x) {
    const double cv = nx[x] * vx[x] + ny[x] * vy[x] + nz[x] * vz[x];
    // The viewer sees this texel's front (n·v > 0), else it is black (§6).
    const double on = (seen[x] > 0.0f) & (cv > 0.0) ? 1.0 : 0.0;
    vis[x] = on;
    cos_v[x] = cv;
    inv_cos_v[x] = on / (on > 0.0 ? cv : 1.0);
    const double vf = on * 0.5 * (1.0 + nz[x]);  // ambient view factor (1 + n_z)/2
    const double t0 = s0[x], t1 = s1[x], t2 = s2[x];
    o0[x] = vf * (a[0] * t0 + a[1] * t1 + a[2] * t2);
    o1[x] = vf * (a[3] * t0 + a[4] * t1 + a[5] * t2);
    o2[x] = vf * (a[6] * t0 + a[7] * t1 + a[8] * t2);
  }
  const double ln2_over_gamma2 = shading.ln2_over_gamma2, beta = shading.beta;
  const double index = shading.refractive_index;
  for (const ViewLamp& lamp : shading.lamps) {
    const ViewLamp c = lamp;
    const std::array<double, 9>& m = c.diffuse;
    for (int x = 0; x < n; ++x) {
      const double X = nx[x], Y = ny[x], Z = nz[x];
      const double cos_l = X * c.lx + Y * c.ly + Z * c.lz;
      const double lit = (vis[x] > 0.0) & (cos_l > 0.0) ? c.intensity : 0.0;  // §6
      // q = (l + v)/|l + v|; l = −v has no bisector and no lobe (ComputeTsGeometryFast).
      const double hx = c.lx + vx[x], hy = c.ly + vy[x], hz = c.lz + vz[x];
      const double h_norm = std::sqrt(hx * hx + hy * hy + hz * hz);
      const double has_q = h_norm >= 1e-12 ? 1.0 : 0.0;
      const double inv_h = 1.0 / (h_norm >= 1e-12 ? h_norm : 1.0);
      const double cos_phi = Min(Max((X * hx + Y * hy + Z * hz) * inv_h, 0.0), 1.0);
      const double cos_q = Min(Max((hx * c.lx + hy * c.ly + hz * c.lz) * inv_h, 0.0), 1.0);
      // D of eq. (11) with φ² from A&S 4.4.46, skipped below e^-100 (< 4e-44).
      const double poly = AcosPolynomial(cos_phi);
      const double exponent = ln2_over_gamma2 * ((1.0 - cos_phi) * poly * poly);
      const double d_all = ExpNonPositive(-Min(exponent, 100.0));
      const double d = exponent <= 100.0 ? d_all : 0.0;
      // G of eq. (13), 0 when cos θ_q ≤ 1e-12 (TsGeometricAttenuation's guard).
      const double k = cos_q > 1e-12 ? 2.0 * cos_phi / (cos_q > 1e-12 ? cos_q : 1.0) : 0.0;
      const double g = Max(Min(Min(k * cos_v[x], k * cos_l), 1.0), 0.0);
      const double spec = has_q * beta * d * Fresnel(cos_q, index) * g * inv_cos_v[x];
      const double fl = lit * cos_l, fs = lit * spec;
      const double t0 = s0[x], t1 = s1[x], t2 = s2[x];
      o0[x] += fl * (m[0] * t0 + m[1] * t1 + m[2] * t2) + fs * c.specular[0];
      o1[x] += fl * (m[3] * t0 + m[4] * t1 + m[5] * t2) + fs * c.specular[1];
      o2[x] += fl * (m[6] * t0 + m[7] * t1 + m[8] * t2) + fs * c.specular[2];
    }
  }
}

}  // namespace

ViewRow::ViewRow(int w) : surface(w), taps(w), vx(w), vy(w), vz(w, 1.0) {}

namespace {

// Canvas::Taps (scene.h) for texture coordinate t on an axis of n texels.
IMPASTO_CLONE_INLINE void Taps(double t, int n, int* i0, int* i1, float* frac) {
  const double f = Min(Max(t * n - 0.5, 0.0), static_cast<double>(n - 1));
  const int i = static_cast<int>(f);
  *i0 = i;
  *i1 = i + 1 < n - 1 ? i + 1 : n - 1;
  *frac = static_cast<float>(f - i);
}

// Per pixel x, the ray direction d0 + x · step (unnormalised: only its line matters):
// Canvas::Intersect against the quad in z = 0 centred on the origin (scene.h) — t = −o_z/d_z,
// hit inside [0, 1]² with its 1e-12 tolerance, u = x/W + 1/2, v = 1/2 − y/H, clamped — then
// the taps, and the view vector (o − p)/|o − p| (Camera::ToViewer).
IMPASTO_WIDE_LOOPS
void HitRow(const Canvas& canvas, const Eigen::Vector3d& origin_mm, const Eigen::Vector3d& d0,
            const Eigen::Vector3d& step, int n, double* __restrict vx, double* __restrict vy,
            double* __restrict vz,
            int* __restrict x0, int* __restrict x1, float* __restrict ax, int* __restrict y0,
            int* __restrict y1, float* __restrict ay, float* __restrict hit) {
  const double ox = origin_mm.x(), oy = origin_mm.y(), oz = origin_mm.z();
  const double inv_w = 1.0 / canvas.width_mm(), inv_h = 1.0 / canvas.height_mm();
  const int nu = canvas.width_px(), nv = canvas.height_px();
  constexpr double kEdge = 1e-12;
  const double ax0 = d0.x(), ay0 = d0.y(), az0 = d0.z();
  const double sx = step.x(), sy = step.y(), sz = step.z();
  for (int x = 0; x < n; ++x) {
    const double dx = ax0 + x * sx, dy = ay0 + x * sy, dz = az0 + x * sz;
    const bool facing = std::abs(dz) >= 1e-12;
    const double t = -oz / (facing ? dz : 1.0);
    const double px = ox + t * dx, py = oy + t * dy;
    const double u = px * inv_w + 0.5, v = 0.5 - py * inv_h;
    const bool in = facing & (t > 0.0) & (u >= -kEdge) & (u <= 1.0 + kEdge) & (v >= -kEdge) &
                    (v <= 1.0 + kEdge);
    hit[x] = in ? 1.0f : 0.0f;
    Taps(Min(Max(u, 0.0), 1.0), nu, &x0[x], &x1[x], &ax[x]);
    Taps(Min(Max(v, 0.0), 1.0), nv, &y0[x], &y1[x], &ay[x]);
    const double ex = ox - px, ey = oy - py, ez = oz;
    const double inv_len = 1.0 / std::sqrt(ex * ex + ey * ey + ez * ez);
    vx[x] = ex * inv_len;
    vy[x] = ey * inv_len;
    vz[x] = ez * inv_len;
  }
}

}  // namespace

void PrepareViewRow(const Canvas& canvas, const Camera& camera, int y, ViewRow* r) {
  const int w = r->surface.width;
  // Camera::Generate's ray is normalize(f + s_x r + s_y u) with s_x linear in the pixel
  // coordinate and r, u ⊥ f, |f| = 1 (view.h, view.cpp: cross products): g / (g·f) recovers
  // f + s_x r + s_y u to rounding, so the row's directions are d(x) = d(0) + x · step, with
  // no square root per pixel.  f is the ray through the image centre (s_x = s_y = 0).
  const Eigen::Vector3d f = camera.Generate(0.5 * w, 0.5 * camera.height_px()).direction;
  auto line = [&](double px) {
    const Eigen::Vector3d g = camera.Generate(px, y + 0.5).direction;
    return Eigen::Vector3d(g / g.dot(f));
  };
  const Eigen::Vector3d d0 = line(0.5);
  const Eigen::Vector3d step =
      w > 1 ? Eigen::Vector3d((line(w - 0.5) - d0) / (w - 1)) : Eigen::Vector3d::Zero();
  PixelTaps& t = r->taps;
  HitRow(canvas, camera.position_mm(), d0, step, w, r->vx.data(), r->vy.data(), r->vz.data(),
         t.x0.data(), t.x1.data(), t.ax.data(), t.y0.data(), t.y1.data(), t.ay.data(),
         t.hit.data());
  GatherPixels(canvas, t, &r->surface);
}

void ShadeViewRow(const ViewShading& shading, ViewRow* r) {
  OrthoRow& s = r->surface;
  for (int x0 = 0; x0 < s.width; x0 += kTile) {
    ShadeViewTile(shading, &s.nx[x0], &s.ny[x0], &s.nz[x0], &s.s0[x0], &s.s1[x0], &s.s2[x0],
                  &s.seen[x0], &r->vx[x0], &r->vy[x0], &r->vz[x0], std::min(kTile, s.width - x0),
                  &s.o0[x0], &s.o1[x0], &s.o2[x0]);
  }
}

}  // namespace impasto::render::fast
