// The reflection model shared by the simulator, the estimator's specular fit and the
// renderer: Lambertian body reflection plus the Torrance–Sparrow varnish lobe,
// METHOD.md eqs (10)–(13).  One implementation, so "simulate then reconstruct" and
// "reconstruct then render" test the same physics; tests compare it against a brute-force
// computation written independently.
//
// Vectors are unit length, in one frame: n the surface normal, l toward the light, v toward
// the viewer.  q = (l + v)/|l + v| is the bisector.
#pragma once

#include <algorithm>
#include <cmath>

#include <Eigen/Core>

namespace impasto::render {

// ln 2, so that D(γ, γ) = 1/2: γ is the lobe's half width at half maximum (eq. 11).
inline constexpr double kLn2 = 0.69314718055994530942;

// Everything eq. (10) needs about one (n, l, v) triple.
struct TsGeometry {
  double cos_theta_l = 0.0;  // n·l
  double cos_theta_v = 0.0;  // n·v
  double cos_phi = 0.0;      // n·q
  double phi_rad = 0.0;      // angle between n and q
  double cos_theta_q = 0.0;  // q·l = q·v
  // n·l > 0 and n·v > 0: the paper renders self-shadows (n·l < 0, n·v < 0) as black (§6).
  bool lit_and_visible = false;
};

inline TsGeometry ComputeTsGeometry(const Eigen::Vector3d& n, const Eigen::Vector3d& l,
                                    const Eigen::Vector3d& v) {
  TsGeometry g;
  g.cos_theta_l = n.dot(l);
  g.cos_theta_v = n.dot(v);
  Eigen::Vector3d h = l + v;
  const double h_norm = h.norm();
  // l = −v has no bisector; it cannot be lit and seen at once, so leave it unlit.
  if (h_norm < 1e-12) return g;
  h /= h_norm;
  g.cos_phi = std::clamp(n.dot(h), -1.0, 1.0);
  g.phi_rad = std::acos(g.cos_phi);
  g.cos_theta_q = std::clamp(h.dot(l), 0.0, 1.0);
  g.lit_and_visible = g.cos_theta_l > 0.0 && g.cos_theta_v > 0.0;
  return g;
}

// D(φ, γ) = exp(−ln 2 · φ² / γ²), eq. (11).  Templated so Ceres can differentiate it.
template <typename T>
T TsDistribution(const T& phi_rad, const T& gamma_rad) {
  using std::exp;
  return exp(-kLn2 * phi_rad * phi_rad / (gamma_rad * gamma_rad));
}

// Fresnel reflectance of an unpolarised dielectric, eq. (12) with the corrected
// g² = n² + c² − 1 (METHOD.md: the extracted text's "n² + cos θ_q − 1" is a typo).
// c = cos θ_q ∈ [0, 1]; at c = 0 (grazing) F = 1, at c = 1 F = ((n−1)/(n+1))².
inline double FresnelDielectric(double cos_theta_q, double refractive_index) {
  const double c = std::clamp(cos_theta_q, 0.0, 1.0);
  const double g2 = refractive_index * refractive_index + c * c - 1.0;
  if (g2 <= 0.0) return 1.0;  // total internal reflection (n < 1); not a varnish case
  const double g = std::sqrt(g2);
  const double gm = g - c;
  const double gp = g + c;
  const double a = c * gp - 1.0;
  const double b = c * gm + 1.0;
  return 0.5 * (gm * gm) / (gp * gp) * (1.0 + (a * a) / (b * b));
}

// Geometric attenuation G = min{1, 2 cosφ cosθ_v / cosθ_q, 2 cosφ cosθ_l / cosθ_q}, eq. (13).
// cos θ_q → 0 only when l → −v, excluded by ComputeTsGeometry; guard anyway.
inline double TsGeometricAttenuation(const TsGeometry& g) {
  if (g.cos_theta_q <= 1e-12) return 0.0;
  const double k = 2.0 * g.cos_phi / g.cos_theta_q;
  return std::clamp(std::min({1.0, k * g.cos_theta_v, k * g.cos_theta_l}), 0.0, 1.0);
}

// The specular factor of eq. (10): β · D(φ,γ) · F(θ_q,n) · G / cos θ_v, which multiplies
// E(λ).  Zero where the surface is self-shadowed or faces away from the viewer.
inline double TsSpecularFactor(const TsGeometry& g, double gamma_rad, double beta,
                               double refractive_index) {
  if (!g.lit_and_visible || gamma_rad <= 0.0) return 0.0;
  return beta * TsDistribution(g.phi_rad, gamma_rad) *
         FresnelDielectric(g.cos_theta_q, refractive_index) * TsGeometricAttenuation(g) /
         g.cos_theta_v;
}

// The same factor with F(θ_q, n) already evaluated — for callers where θ_q is constant over
// many pixels (a distant lamp seen by an orthographic camera: q is then fixed).  D is skipped
// where ln2 φ²/γ² > 100, i.e. D < 4e-44: below anything a float or a camera can hold.
inline double TsSpecularFactorWithFresnel(const TsGeometry& g, double gamma_rad, double beta,
                                          double fresnel) {
  if (!g.lit_and_visible || gamma_rad <= 0.0) return 0.0;
  const double exponent = kLn2 * g.phi_rad * g.phi_rad / (gamma_rad * gamma_rad);
  if (exponent > 100.0) return 0.0;
  return beta * std::exp(-exponent) * fresnel * TsGeometricAttenuation(g) / g.cos_theta_v;
}

// The diffuse factor of eq. (10): cos θ_l, which multiplies S(λ) E(λ); 0 in self-shadow.
inline double LambertFactor(const TsGeometry& g) {
  return g.lit_and_visible ? g.cos_theta_l : 0.0;
}

}  // namespace impasto::render

// ---- Added by the renderer: a faster geometry for the renderer's fast path. ----
namespace impasto::render {

// arccos on [0, 1] by Abramowitz & Stegun (1964) eq. 4.4.46: acos x = √(1−x) Σ a_k x^k with
// |error| ≤ 2e-8 rad (2.18e-8 measured, at x = 0).  Used only where n·q ≥ 0 is guaranteed
// (lit and visible: q ∝ l + v).  AcosPolynomial is the sum, for x already in [0, 1]: the
// renderer's vector kernel uses φ² = (1 − x) · sum² and so needs no square root.
inline double AcosPolynomial(double x) {
  return 1.5707963050 +
         x * (-0.2145988016 +
              x * (0.0889789874 +
                   x * (-0.0501743046 +
                        x * (0.0308918810 +
                             x * (-0.0170881256 + x * (0.0066700901 + x * -0.0012624911))))));
}
inline double AcosUnitInterval(double x) {
  x = std::clamp(x, 0.0, 1.0);
  return std::sqrt(1.0 - x) * AcosPolynomial(x);
}

// ComputeTsGeometry with φ from AcosUnitInterval when lit and visible (there n·q ≥ 0); the
// result differs from ComputeTsGeometry only in phi_rad, by at most 2.2e-8 rad.
inline TsGeometry ComputeTsGeometryFast(const Eigen::Vector3d& n, const Eigen::Vector3d& l,
                                        const Eigen::Vector3d& v) {
  TsGeometry g;
  g.cos_theta_l = n.dot(l);
  g.cos_theta_v = n.dot(v);
  g.lit_and_visible = g.cos_theta_l > 0.0 && g.cos_theta_v > 0.0;
  if (!g.lit_and_visible) return g;
  Eigen::Vector3d h = l + v;
  const double h_norm = h.norm();
  if (h_norm < 1e-12) {
    g.lit_and_visible = false;
    return g;
  }
  h /= h_norm;
  g.cos_phi = std::clamp(n.dot(h), -1.0, 1.0);
  g.phi_rad = AcosUnitInterval(g.cos_phi);
  g.cos_theta_q = std::clamp(h.dot(l), 0.0, 1.0);
  return g;
}

}  // namespace impasto::render
