#include "render/fast_ortho.h"

#include <algorithm>
#include <cmath>

#include "render/fast_math.h"
#include "render/fast_simd.h"
#include "render/reflection.h"

namespace impasto::render::fast {

namespace {

// One tile: ambient first (it sets o), then each lamp adds its term.  Selects, not branches,
// so every loop is straight-line code over contiguous arrays.
IMPASTO_WIDE_LOOPS
void ShadeTile(const OrthoShading& shading, const float* __restrict nx,
               const float* __restrict ny, const float* __restrict nz,
               const float* __restrict s0, const float* __restrict s1,
               const float* __restrict s2, const float* __restrict seen, int n,
               double* __restrict o0, double* __restrict o1, double* __restrict o2) {
  alignas(64) double inv_cos_v[kTile];
  const std::array<double, 9> a = shading.ambient;
  for (int x = 0; x < n; ++x) {
    const double z = nz[x];
    inv_cos_v[x] = 1.0 / z;  // n·v = N.Z > 0 where seen, 1 elsewhere
    const double vf = seen[x] * 0.5 * (1.0 + z);  // ambient view factor (1 + n_z)/2
    const double t0 = s0[x], t1 = s1[x], t2 = s2[x];
    o0[x] = vf * (a[0] * t0 + a[1] * t1 + a[2] * t2);
    o1[x] = vf * (a[3] * t0 + a[4] * t1 + a[5] * t2);
    o2[x] = vf * (a[6] * t0 + a[7] * t1 + a[8] * t2);
  }
  const double ln2_over_gamma2 = shading.ln2_over_gamma2;
  for (const OrthoLamp& lamp : shading.lamps) {
    const OrthoLamp c = lamp;  // locals: the compiler then knows the stores below miss them
    const std::array<double, 9>& m = c.diffuse;
    for (int x = 0; x < n; ++x) {
      const double X = nx[x], Y = ny[x], Z = nz[x];
      const double cos_l = X * c.lx + Y * c.ly + Z * c.lz;
      const double lit = (seen[x] > 0.0f) & (cos_l > 0.0) ? c.intensity : 0.0;  // §6
      // cos φ = n·q; on [0, 1] (for n·q < 0 the lobe's G below is 0 either way).
      const double cos_phi = Min(Max(X * c.qx + Y * c.qy + Z * c.qz, 0.0), 1.0);
      // φ² by A&S 4.4.46 (reflection.h AcosPolynomial), D = exp(−ln2 φ²/γ²) of eq. (11),
      // skipped where the exponent exceeds 100 (D < 4e-44), as TsSpecularFactorWithFresnel.
      const double poly = AcosPolynomial(cos_phi);
      const double exponent = ln2_over_gamma2 * ((1.0 - cos_phi) * poly * poly);
      const double d_all = ExpNonPositive(-Min(exponent, 100.0));
      const double d = exponent <= 100.0 ? d_all : 0.0;
      // G = clamp(min{1, k cos θ_v, k cos θ_l}, 0, 1), k = 2 cos φ / cos θ_q: eq. (13).
      const double k = c.two_over_cos_q * cos_phi;
      const double g = Max(Min(Min(k * Z, k * cos_l), 1.0), 0.0);
      const double spec = c.beta_fresnel * d * g * inv_cos_v[x];  // β D F G / cos θ_v
      const double fl = lit * cos_l, fs = lit * spec;
      const double t0 = s0[x], t1 = s1[x], t2 = s2[x];
      o0[x] += fl * (m[0] * t0 + m[1] * t1 + m[2] * t2) + fs * c.specular[0];
      o1[x] += fl * (m[3] * t0 + m[4] * t1 + m[5] * t2) + fs * c.specular[1];
      o2[x] += fl * (m[6] * t0 + m[7] * t1 + m[8] * t2) + fs * c.specular[2];
    }
  }
}

}  // namespace

OrthoRow::OrthoRow(int w)
    : width(w), nx(w), ny(w), nz(w, 1.0f), s0(w), s1(w), s2(w), seen(w), o0(w), o1(w), o2(w) {}

void ShadeRow(const OrthoShading& shading, OrthoRow* r) {
  for (int x0 = 0; x0 < r->width; x0 += kTile) {
    const int n = std::min(kTile, r->width - x0);
    ShadeTile(shading, &r->nx[x0], &r->ny[x0], &r->nz[x0], &r->s0[x0], &r->s1[x0], &r->s2[x0],
              &r->seen[x0], n, &r->o0[x0], &r->o1[x0], &r->o2[x0]);
  }
}

}  // namespace impasto::render::fast
