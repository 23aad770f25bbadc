// Checks reflection.h (METHOD.md eqs 10–13) against an independent computation written
// differently: angles by atan2 of cross and dot products, the bisector by rotating l toward v
// through half their angle, Fresnel from the s- and p-polarised amplitude coefficients
// (Born & Wolf, Principles of Optics, §1.5.2) rather than the paper's closed form (12).
#include <cmath>
#include <limits>
#include <random>

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include "render/reflection.h"

namespace impasto::render {
namespace {

using Eigen::Vector3d;

double AngleBetween(const Vector3d& a, const Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

// Bisector of l and v: rotate l toward v by half the angle ω between them.
Vector3d BisectorByRotation(const Vector3d& l, const Vector3d& v) {
  const double omega = AngleBetween(l, v);
  Vector3d w = v - l * l.dot(v);  // component of v orthogonal to l
  if (w.norm() < 1e-15) return l;   // l = v
  w.normalize();
  return std::cos(omega / 2) * l + std::sin(omega / 2) * w;
}

// Unpolarised Fresnel reflectance of a dielectric of index n from the amplitude ratios.
double FresnelByPolarisation(double theta_i_rad, double n) {
  const double sin_t = std::sin(theta_i_rad) / n;
  const double cos_t = std::sqrt(1.0 - sin_t * sin_t);
  const double cos_i = std::cos(theta_i_rad);
  const double rs = (cos_i - n * cos_t) / (cos_i + n * cos_t);
  const double rp = (n * cos_i - cos_t) / (n * cos_i + cos_t);
  return 0.5 * (rs * rs + rp * rp);
}

struct Brute {
  double lambert;
  double specular;
};

Brute BruteForce(const Vector3d& n, const Vector3d& l, const Vector3d& v, double gamma,
                 double beta, double index) {
  const double theta_l = AngleBetween(n, l);
  const double theta_v = AngleBetween(n, v);
  if (theta_l >= M_PI / 2 || theta_v >= M_PI / 2) return {0.0, 0.0};
  const Vector3d q = BisectorByRotation(l, v);
  const double phi = AngleBetween(n, q);
  const double theta_q = AngleBetween(q, l);
  const double d = std::exp(-std::log(2.0) * (phi / gamma) * (phi / gamma));
  const double f = FresnelByPolarisation(theta_q, index);
  const double g = std::min({1.0, 2 * std::cos(phi) * std::cos(theta_v) / std::cos(theta_q),
                             2 * std::cos(phi) * std::cos(theta_l) / std::cos(theta_q)});
  return {std::cos(theta_l), beta * d * f * g / std::cos(theta_v)};
}

Vector3d FromAngles(double theta_rad, double azimuth_rad) {
  return {std::sin(theta_rad) * std::cos(azimuth_rad), std::sin(theta_rad) * std::sin(azimuth_rad),
          std::cos(theta_rad)};
}

TEST(ReflectionTest, MatchesIndependentBruteForceOnRandomGeometry) {
  std::mt19937_64 rng(20261213);
  std::uniform_real_distribution<double> theta(0.0, 1.4), az(0.0, 2 * M_PI);
  std::uniform_real_distribution<double> gamma(0.03, 0.5), beta(0.1, 200.0);
  int lit = 0;
  for (int i = 0; i < 20000; ++i) {
    const Vector3d n = FromAngles(theta(rng) * 0.6, az(rng));
    const Vector3d l = FromAngles(theta(rng), az(rng));
    const Vector3d v = FromAngles(theta(rng), az(rng));
    const double g = gamma(rng), b = beta(rng);
    const TsGeometry geo = ComputeTsGeometry(n, l, v);
    const Brute want = BruteForce(n, l, v, g, b, 1.45);
    lit += geo.lit_and_visible;
    // Tolerance: acos near 1 loses about sqrt(eps) ≈ 1.5e-8 rad in φ; D changes by
    // 2 ln2 φ δφ / γ² relative, below 1e-6 for γ ≥ 0.03.  Everything else is rounding.
    EXPECT_NEAR(LambertFactor(geo), want.lambert, 1e-12);
    EXPECT_NEAR(TsSpecularFactor(geo, g, b, 1.45), want.specular,
                1e-6 * std::max(1.0, std::abs(want.specular)))
        << "n=" << n.transpose() << " l=" << l.transpose() << " v=" << v.transpose();
  }
  EXPECT_GT(lit, 5000);  // the sample really exercised lit geometry
}

TEST(ReflectionTest, FresnelAtNormalIncidenceIsClosedForm) {
  for (double n : {1.33, 1.45, 1.5, 2.0}) {
    const double want = std::pow((n - 1) / (n + 1), 2);
    EXPECT_NEAR(FresnelDielectric(1.0, n), want, 1e-15) << n;  // exact up to rounding
  }
}

TEST(ReflectionTest, FresnelMatchesPolarisationFormAndTendsToOneAtGrazing) {
  for (double deg = 0.0; deg < 89.9; deg += 0.5) {
    const double rad = deg * M_PI / 180.0;
    // Eq. (12) and the s/p form are algebraically equal: agreement to rounding (1e-12).
    EXPECT_NEAR(FresnelDielectric(std::cos(rad), 1.45), FresnelByPolarisation(rad, 1.45), 1e-12)
        << deg;
  }
  EXPECT_DOUBLE_EQ(FresnelDielectric(0.0, 1.45), 1.0);
  EXPECT_GT(FresnelDielectric(1e-6, 1.45), 0.9999);  // dF/dc at c=0 is −2/√(n²−1)·… ≈ −3.8
  EXPECT_GT(FresnelDielectric(1e-3, 1.45), FresnelDielectric(1e-2, 1.45));
}

TEST(ReflectionTest, DistributionIsOneHalfAtGamma) {
  for (double g : {0.01, 0.07, 0.3, 1.0}) {
    EXPECT_NEAR(TsDistribution(g, g), 0.5, 1e-15);  // exp(−ln 2) = 1/2
    EXPECT_DOUBLE_EQ(TsDistribution(0.0, g), 1.0);
  }
}

// In the plane y = 0 with n = z: l at +a, v at −b.  Then φ = (a − b)/2 and θ_q = (a + b)/2.
double GInPlane(double a_deg, double b_deg) {
  const double a = a_deg * M_PI / 180, b = b_deg * M_PI / 180;
  const Vector3d n(0, 0, 1), l(std::sin(a), 0, std::cos(a)), v(-std::sin(b), 0, std::cos(b));
  return TsGeometricAttenuation(ComputeTsGeometry(n, l, v));
}

TEST(ReflectionTest, GeometricAttenuationHasThreeRegimes) {
  // Unoccluded: l = v = n gives G = 1.
  EXPECT_DOUBLE_EQ(GInPlane(0, 0), 1.0);
  EXPECT_DOUBLE_EQ(GInPlane(20, 20), 1.0);
  const double phi = 35 * M_PI / 180, theta_q = 45 * M_PI / 180;
  // Masking: the viewer grazes (b = 80°), G = 2 cosφ cosθ_v / cosθ_q.
  const double masking = 2 * std::cos(phi) * std::cos(80 * M_PI / 180) / std::cos(theta_q);
  EXPECT_NEAR(GInPlane(10, 80), masking, 1e-12);
  EXPECT_LT(masking, 1.0);
  // Shadowing: the light grazes, G = 2 cosφ cosθ_l / cosθ_q (same value by symmetry).
  EXPECT_NEAR(GInPlane(80, 10), masking, 1e-12);
  const TsGeometry geo = ComputeTsGeometry(Vector3d(0, 0, 1), FromAngles(80 * M_PI / 180, 0),
                                           FromAngles(10 * M_PI / 180, M_PI));
  EXPECT_NEAR(TsGeometricAttenuation(geo), 2 * geo.cos_phi * geo.cos_theta_l / geo.cos_theta_q,
              1e-12);
}

TEST(ReflectionTest, SelfShadowAndBacksideAreBlack) {
  const Vector3d n(0, 0, 1);
  const TsGeometry below = ComputeTsGeometry(n, FromAngles(1.7, 0), FromAngles(0.2, 1));
  EXPECT_EQ(LambertFactor(below), 0.0);
  EXPECT_EQ(TsSpecularFactor(below, 0.1, 10, 1.45), 0.0);
  const TsGeometry behind = ComputeTsGeometry(n, FromAngles(0.2, 0), FromAngles(1.7, 1));
  EXPECT_EQ(LambertFactor(behind), 0.0);
  EXPECT_EQ(TsSpecularFactor(behind, 0.1, 10, 1.45), 0.0);
}

TEST(ReflectionTest, NoNanAtGrazingOrOppositeDirections) {
  const Vector3d n(0, 0, 1);
  const double tiny = std::numeric_limits<double>::denorm_min();
  const Vector3d grazing_cases[][2] = {
      {Vector3d(1, 0, 0), Vector3d(-1, 0, 0)},                       // l = −v: no bisector
      {Vector3d(1, 0, 0), Vector3d(0, 0, 1)},                        // n·l = 0
      {Vector3d(1, 0, tiny).normalized(), Vector3d(0, 1, tiny).normalized()},
      {Vector3d(0, 0, 1), Vector3d(1, 0, 1e-300).normalized()},      // n·v → 0
      {Vector3d(0.6, 0, 0.8), Vector3d(-0.6, 0, 0.8)},               // mirror
  };
  for (const auto& c : grazing_cases) {
    const TsGeometry geo = ComputeTsGeometry(n, c[0], c[1]);
    for (double gamma : {0.0, 1e-9, 0.07}) {
      const double s = TsSpecularFactor(geo, gamma, 164, 1.45);
      EXPECT_TRUE(std::isfinite(s)) << c[0].transpose() << " | " << c[1].transpose();
      EXPECT_GE(s, 0.0);
    }
    EXPECT_TRUE(std::isfinite(LambertFactor(geo)));
    EXPECT_TRUE(std::isfinite(TsGeometricAttenuation(geo)));
  }
}

TEST(ReflectionTest, FastArccosAndPrecomputedFresnelMatchTheReference) {
  for (double x = 0.0; x <= 1.0; x += 1.0 / 4096) {
    // Abramowitz & Stegun 4.4.46 states |ε| ≤ 2e-8 rad; with its 10-digit coefficients the
    // measured worst case is 2.18e-8 (at x = 0: a0 = 1.5707963050 vs π/2), hence 2.5e-8.
    EXPECT_NEAR(AcosUnitInterval(x), std::acos(x), 2.5e-8) << x;
  }
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> theta(0.0, 1.4), az(0.0, 2 * M_PI);
  for (int i = 0; i < 2000; ++i) {
    const Vector3d n = FromAngles(theta(rng) * 0.5, az(rng));
    const Vector3d l = FromAngles(theta(rng), az(rng)), v = FromAngles(theta(rng), az(rng));
    const TsGeometry ref = ComputeTsGeometry(n, l, v), fast = ComputeTsGeometryFast(n, l, v);
    ASSERT_EQ(ref.lit_and_visible, fast.lit_and_visible);
    if (!ref.lit_and_visible) continue;
    EXPECT_NEAR(fast.phi_rad, ref.phi_rad, 2.5e-8);
    const double f = FresnelDielectric(ref.cos_theta_q, 1.45);
    // Same formula, F passed in: equal to rounding, except where D < 4e-44 is cut to 0.
    EXPECT_NEAR(TsSpecularFactorWithFresnel(ref, 0.1, 50, f), TsSpecularFactor(ref, 0.1, 50, 1.45),
                1e-12);
  }
}

}  // namespace
}  // namespace impasto::render
