// Tests of the varnish-lobe fit, eqs (14)–(18): exact recovery from noise-free samples made
// with render/reflection.h (the simulator's physics), robustness to noise, outliers and a
// poor start, the declines, grazing geometry, and the Jacobian of the Ceres functor.
#include "estimator/specular.h"

#include <cmath>
#include <random>

#include <ceres/gradient_checker.h>
#include <gtest/gtest.h>

#include "estimator/specular_residual.h"
#include "estimator/specular_samples.h"
#include "render/reflection.h"

namespace impasto::estimator {
namespace {

constexpr double kGamma = 0.07;  // the default roughness, rad
constexpr double kBeta = 60.0;   // β·F(normal) ≈ 2 white units: highlights as in the paper
constexpr double kIndex = 1.45;

struct Noise {
  double normal_deg = 0.0;     // per-component Gaussian noise on the estimated normals
  double relative = 0.0;       // multiplicative noise on ρ_S
  double absolute = 0.0;       // additive noise on ρ_S (white units)
  double outliers = 0.0;       // fraction of candidates whose ρ_S is replaced at random
};

// TOP plus 8 azimuths at 45° incidence (METHOD.md §2).
std::vector<Eigen::Vector3d> BoothLights() {
  std::vector<Eigen::Vector3d> l{{0.0, 0.0, 1.0}};
  for (int k = 0; k < 8; ++k) {
    const double a = k * M_PI / 4.0, s = std::sin(M_PI / 4.0);
    l.emplace_back(s * std::cos(a), s * std::sin(a), std::cos(M_PI / 4.0));
  }
  return l;
}

// A dome of normals (tilt 0 at the centre to 45° at the edge, so every light's mirror
// direction is on it) and, per pixel, the brightest light's ρ_S = ρ′ − ρ_D of eq. (16)
// computed from eq. (10) with render::TsSpecularFactor, divided by cos θ_l as eq. (15) does.
struct Scene {
  imaging::ImageF normals;
  SpecularFitInput input;
};

Scene MakeDome(int size, double beta, const Noise& noise, unsigned seed) {
  Scene sc;
  sc.normals = imaging::ImageF(size, size, 3);
  sc.input.light_directions = BoothLights();
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0.0, 1.0);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double r = 0.5 * size / std::sin(M_PI / 4.0);
  const Eigen::Vector3d v(0, 0, 1);
  for (int y = 0; y < size; ++y) {
    for (int x = 0; x < size; ++x) {
      const double dx = (x + 0.5 - 0.5 * size) / r, dy = (y + 0.5 - 0.5 * size) / r;
      const Eigen::Vector3d n(dx, dy, std::sqrt(std::max(0.0, 1.0 - dx * dx - dy * dy)));
      int best = 0;
      double best_s = -1.0;
      for (size_t j = 0; j < sc.input.light_directions.size(); ++j) {
        const auto geo = render::ComputeTsGeometry(n, sc.input.light_directions[j], v);
        if (!geo.lit_and_visible) continue;
        const double s = render::TsSpecularFactor(geo, kGamma, beta, kIndex) / geo.cos_theta_l;
        if (s > best_s) best_s = s, best = static_cast<int>(j);
      }
      double s = best_s * (1.0 + noise.relative * g(rng)) + noise.absolute * g(rng);
      if (u(rng) < noise.outliers) s = u(rng) * 2.0 * beta * 0.04;
      Eigen::Vector3d noisy = n;
      if (noise.normal_deg > 0) {
        noisy += Eigen::Vector3d(g(rng), g(rng), g(rng)) * (noise.normal_deg * M_PI / 180.0);
        noisy.normalize();
      }
      for (int c = 0; c < 3; ++c) sc.normals.at(x, y, c) = static_cast<float>(noisy(c));
      sc.input.candidates.push_back({x, y, best, Eigen::Vector3d::Constant(s)});
    }
  }
  sc.input.normals = &sc.normals;
  sc.input.refractive_index = kIndex;
  return sc;
}

TEST(SpecularTest, TransformOfEq17GivesExactlyBetaTimesDForSimulatedSamples) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-0.6, 0.6);
  const Eigen::Vector3d v(0, 0, 1);
  int checked = 0;
  for (int t = 0; t < 2000; ++t) {
    const Eigen::Vector3d n = Eigen::Vector3d(u(rng), u(rng), 1.0).normalized();
    const Eigen::Vector3d l = Eigen::Vector3d(u(rng), u(rng), 0.8).normalized();
    const auto geo = render::ComputeTsGeometry(n, l, v);
    if (!geo.lit_and_visible) continue;
    // What the flat-fielded ρ_S of eq. (16) holds: the specular term of eq. (10) over cos θ_l.
    const double rho_s = render::TsSpecularFactor(geo, kGamma, kBeta, kIndex) / geo.cos_theta_l;
    const TransformedSample s =
        TransformSpecularSample(n, l, v, SpecularIntensity(Eigen::Vector3d::Constant(rho_s)),
                                kIndex);
    if (!s.usable) continue;
    const double expect = kBeta * render::TsDistribution(geo.phi_rad, kGamma);
    EXPECT_NEAR(s.rho_s, expect, 1e-12 * kBeta) << "t = " << t;  // round-off only
    ++checked;
  }
  EXPECT_GT(checked, 1000);
}

TEST(SpecularTest, NoiseFreeSamplesRecoverGammaAndBetaToOnePartPerMillion) {
  Scene sc = MakeDome(160, kBeta, {}, 1);
  SpecularFitOptions opt;
  // No smoothing: exact normals must stay exact (a Gaussian blur of the dome's normals
  // shifts them by O(σ²·curvature), which would bias γ beyond 1e-6).
  opt.smoothing_sigma_px = 0.0;
  auto fit = FitSpecularLobe(sc.input, opt);
  ASSERT_TRUE(fit.ok()) << fit.error().ToString();
  ASSERT_TRUE(fit->lobe.present) << fit->lobe.reason;
  EXPECT_NEAR(fit->lobe.gamma_rad / kGamma, 1.0, 1e-6);
  EXPECT_NEAR(fit->lobe.beta / kBeta, 1.0, 1e-6);
  EXPECT_EQ(fit->lobe.refractive_index, kIndex);
  EXPECT_LT(fit->rms_residual, 1e-6 * kBeta);
  EXPECT_FALSE(fit->phi_rad.empty());
  EXPECT_EQ(fit->phi_rad.size(), fit->rho_s.size());
}

TEST(SpecularTest, NoiseAndTenPercentOutliersStayWithinFiveAndTenPercent) {
  Noise noise;
  noise.normal_deg = 1.0;
  noise.relative = 0.05;
  noise.absolute = 0.01;
  noise.outliers = 0.10;
  Scene sc = MakeDome(160, kBeta, noise, 2);
  SpecularFitOptions opt;
  // 1° of normal noise on a smooth dome: here the paper's 2-D smoothing helps (it is off by
  // default because on real relief it flattens the ridges that carry the highlights).
  opt.smoothing_sigma_px = 1.5;
  auto fit = FitSpecularLobe(sc.input, opt);
  ASSERT_TRUE(fit.ok()) << fit.error().ToString();
  ASSERT_TRUE(fit->lobe.present) << fit->lobe.reason;
  std::printf("noisy fit: %s\n", fit->lobe.reason.c_str());
  EXPECT_NEAR(fit->lobe.gamma_rad / kGamma, 1.0, 0.05);  // the targets
  EXPECT_NEAR(fit->lobe.beta / kBeta, 1.0, 0.10);
}

TEST(SpecularTest, PoorStartAtGammaHalfARadianStillConverges) {
  Scene sc = MakeDome(160, kBeta, {}, 3);
  SpecularFitOptions opt;
  opt.smoothing_sigma_px = 0.0;
  opt.data_driven_start = false;
  opt.initial_gamma_rad = 0.5;  // 7× too wide
  opt.initial_beta = 5.0;       // 12× too small
  auto fit = FitSpecularLobe(sc.input, opt);
  ASSERT_TRUE(fit.ok()) << fit.error().ToString();
  ASSERT_TRUE(fit->lobe.present) << fit->lobe.reason;
  EXPECT_NEAR(fit->lobe.gamma_rad / kGamma, 1.0, 1e-6);  // same optimum as the good start
  EXPECT_NEAR(fit->lobe.beta / kBeta, 1.0, 1e-6);
}

TEST(SpecularTest, NoHighlightsDeclinesWithAStatedReason) {
  // A matte varnish: β so small that ρ_S stays below min_rho_s everywhere.
  Scene sc = MakeDome(64, 0.2, {}, 4);
  auto fit = FitSpecularLobe(sc.input, {});
  ASSERT_TRUE(fit.ok()) << fit.error().ToString();
  EXPECT_FALSE(fit->lobe.present);
  EXPECT_NE(fit->lobe.reason.find("< min_samples"), std::string::npos) << fit->lobe.reason;
  EXPECT_EQ(fit->lobe.gamma_rad, 0.0);
  EXPECT_EQ(fit->lobe.beta, 0.0);
}

TEST(SpecularTest, AllSamplesAtOnePhiDeclineAsTooNarrowToDetermineGamma) {
  // A flat painting under the TOP lamp only: every sample sits at φ = 0, the mirror peak,
  // which fixes β·D(0) but says nothing about the width γ.
  imaging::ImageF flat(32, 32, 3, 0.0f);
  SpecularFitInput in;
  in.normals = &flat;
  in.light_directions = {{0, 0, 1}};
  for (int y = 0; y < 32; ++y) {
    for (int x = 0; x < 32; ++x) {
      flat.at(x, y, 2) = 1.0f;
      in.candidates.push_back({x, y, 0, Eigen::Vector3d::Constant(2.0)});
    }
  }
  auto fit = FitSpecularLobe(in, {});
  ASSERT_TRUE(fit.ok()) << fit.error().ToString();
  EXPECT_FALSE(fit->lobe.present);
  EXPECT_NE(fit->lobe.reason.find("too narrow"), std::string::npos) << fit->lobe.reason;
}

TEST(SpecularTest, GrazingFresnelAndGeometryDenominatorsStayFinite) {
  // F at grazing incidence → 1 (c → 0 in eq. 12) and ((n−1)/(n+1))² at normal incidence.
  EXPECT_NEAR(render::FresnelDielectric(0.0, kIndex), 1.0, 1e-12);
  EXPECT_NEAR(render::FresnelDielectric(1e-300, kIndex), 1.0, 1e-12);
  EXPECT_NEAR(render::FresnelDielectric(1.0, kIndex), std::pow(0.45 / 2.45, 2), 1e-12);
  const Eigen::Vector3d v(0, 0, 1);
  // Light almost opposite the view (cos θ_q → 0), light grazing the surface (cos θ_l → 0),
  // a surface seen edge-on (cos θ_v → 0): unusable or finite, never NaN/Inf.
  const std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>> cases = {
      {Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(1e-9, 0, -1).normalized()},
      {Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(1, 0, 1e-12).normalized()},
      {Eigen::Vector3d(1, 0, 1e-12).normalized(), Eigen::Vector3d(1, 0, 1).normalized()},
      {Eigen::Vector3d(1, 0, 1e-12).normalized(), Eigen::Vector3d(0, 1, 1e-12).normalized()},
  };
  for (const auto& [n, l] : cases) {
    const TransformedSample s = TransformSpecularSample(n, l, v, 1.0, kIndex);
    EXPECT_TRUE(std::isfinite(s.rho_s) && std::isfinite(s.phi_rad));
  }
  // The same grazing candidates mixed into a real fit change nothing and leave outputs finite.
  Scene sc = MakeDome(96, kBeta, {}, 6);
  sc.normals.at(0, 0, 0) = 1.0f, sc.normals.at(0, 0, 1) = 0.0f, sc.normals.at(0, 0, 2) = 1e-7f;
  sc.normals.at(1, 0, 0) = NAN;
  sc.input.candidates.push_back({0, 0, 1, Eigen::Vector3d::Constant(1e30)});
  sc.input.candidates.push_back({1, 0, 2, Eigen::Vector3d(NAN, 1, INFINITY)});
  auto fit = FitSpecularLobe(sc.input, {});
  ASSERT_TRUE(fit.ok()) << fit.error().ToString();
  EXPECT_TRUE(std::isfinite(fit->lobe.gamma_rad) && std::isfinite(fit->lobe.beta));
  EXPECT_TRUE(std::isfinite(fit->rms_residual));
  for (double p : fit->phi_rad) EXPECT_TRUE(std::isfinite(p));
  for (double r : fit->rho_s) EXPECT_TRUE(std::isfinite(r));
}

TEST(SpecularTest, CeresFunctorJacobianMatchesNumericDifferences) {
  std::unique_ptr<ceres::CostFunction> cost(SpecularLobeResidual::Create(0.05, 12.0));
  ceres::NumericDiffOptions numeric;
  // The checker differentiates numerically by Ridders' method, whose first step is relative
  // to the block's largest entry (β = 50): a step that size crosses γ = 0, where D is even in
  // γ, and ruins the reference.  Start 100× smaller.
  numeric.ridders_relative_initial_step_size = 1e-4;
  for (const double phi : {0.0, 0.03, 0.07, 0.2}) {
    std::unique_ptr<ceres::CostFunction> c(SpecularLobeResidual::Create(phi, 12.0));
    const std::vector<const ceres::Manifold*>* no_manifolds = nullptr;
    ceres::GradientChecker ck(c.get(), no_manifolds, numeric);
    double params[2] = {0.08, 50.0};
    const double* blocks[1] = {params};
    ceres::GradientChecker::ProbeResults results;
    // Relative precision 1e-7: central differences of a smooth exponential.
    EXPECT_TRUE(ck.Probe(blocks, 1e-7, &results)) << results.error_log;
  }
  // And the residual itself is eq. (18)'s ρ_S − β·D(φ,γ).
  double params[2] = {0.07, 60.0}, r = 0.0;
  const double* blocks[1] = {params};
  ASSERT_TRUE(cost->Evaluate(blocks, &r, nullptr));
  EXPECT_NEAR(r, 12.0 - 60.0 * std::exp(-render::kLn2 * 0.05 * 0.05 / (0.07 * 0.07)), 1e-12);
}

TEST(SpecularTest, MalformedInputsAreErrorsNotCrashes) {
  SpecularFitInput in;
  EXPECT_FALSE(FitSpecularLobe(in, {}).ok());  // no normals
  imaging::ImageF normals(8, 8, 3, 0.0f);
  in.normals = &normals;
  in.light_directions = {{0, 0, 1}};
  in.candidates = {{3, 3, 1, Eigen::Vector3d::Ones()}};  // light 1 of 1 lamp (0-based)
  auto bad_light = FitSpecularLobe(in, {});
  ASSERT_FALSE(bad_light.ok());
  EXPECT_NE(bad_light.error().where.find("candidate 0"), std::string::npos);
  in.candidates = {{8, 3, 0, Eigen::Vector3d::Ones()}};
  EXPECT_FALSE(FitSpecularLobe(in, {}).ok());
  in.candidates.clear();
  in.light_directions = {{0, 0, 0}};
  EXPECT_FALSE(FitSpecularLobe(in, {}).ok());
  in.light_directions = {{0, 0, 1}};
  in.refractive_index = 0.9;
  EXPECT_FALSE(FitSpecularLobe(in, {}).ok());
  SpecularFitOptions bad_options;
  bad_options.phi_bins = 0;
  EXPECT_FALSE(FitSpecularLobe(in, bad_options).ok());
  // No candidates at all is thin data, not an error.
  in.refractive_index = kIndex;
  auto none = FitSpecularLobe(in, {});
  ASSERT_TRUE(none.ok());
  EXPECT_FALSE(none->lobe.present);
}

}  // namespace
}  // namespace impasto::estimator
