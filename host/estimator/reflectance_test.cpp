// Tests of the reflectance solve, eqs (6)–(9): exact recovery inside the span, colour accuracy
// on the ColorChecker through a real camera, the near-singular H, and the physical bounds.
#include "estimator/reflectance.h"

#include <cmath>
#include <cstdio>
#include <random>

#include <Eigen/Dense>
#include <gtest/gtest.h>

#include "estimator/reflectance_bounded.h"
#include "spectral/colour.h"
#include "spectral/library.h"

namespace impasto::estimator {
namespace {

constexpr int kN = spectral::kNumSamples;

// ρ′ of eq. (6) computed straight from eq. (1), independently of H: the pixel's output over
// the white board's, each ∫ E S R_i dλ.
Eigen::Vector3d RhoPrime(const spectral::CameraSensitivities& cam, const spectral::Spectrum& e,
                         const spectral::Spectrum& s) {
  Eigen::Vector3d out;
  for (int i = 0; i < 3; ++i) {
    out(i) = spectral::Integrate(e, s, cam.rgb[static_cast<size_t>(i)]) /
             spectral::Integrate(e, cam.rgb[static_cast<size_t>(i)]);
  }
  return out;
}

spectral::Spectrum FromSigma(const Basis& b, const Eigen::Vector3d& s) {
  return Reconstruct(b, {s(0), s(1), s(2)});
}

struct Fixture {
  spectral::CameraSensitivities camera;
  spectral::Spectrum a, d65;
  Basis basis;
  spectral::Cmfs cmfs;
};

Fixture Load() {
  Fixture f;
  auto cam = spectral::LoadCamera(spectral::kDefaultCamera);
  auto a = spectral::LoadIlluminant("A");
  auto d65 = spectral::LoadIlluminant("D65");
  auto basis = DefaultBasis();
  auto cmfs = spectral::LoadObserver();
  EXPECT_TRUE(cam.ok() && a.ok() && d65.ok() && basis.ok() && cmfs.ok());
  if (cam.ok()) f.camera = *cam;
  if (a.ok()) f.a = *a;
  if (d65.ok()) f.d65 = *d65;
  if (basis.ok()) f.basis = *basis;
  if (cmfs.ok()) f.cmfs = *cmfs;
  return f;
}

TEST(ReflectanceTest, RecoversCoefficientsExactlyWhenTheSpectrumIsInTheSpan) {
  const Fixture f = Load();
  auto model = ReflectanceModel::Create(f.camera, f.a, f.basis);
  ASSERT_TRUE(model.ok()) << model.error().ToString();
  EXPECT_FALSE(model->regularised());
  // A physical spectrum inside the span: the projection of a mid grey-green.
  spectral::Spectrum target;
  for (int l = 0; l < kN; ++l) target[l] = 0.3 + 0.2 * std::sin(l * 0.08);
  const auto p = ProjectOntoBasis(f.basis, target);
  const Eigen::Vector3d sigma(p[0], p[1], p[2]);
  const spectral::Spectrum s = FromSigma(f.basis, sigma);
  ASSERT_GT(s.Min(), 0.0);
  ASSERT_LT(s.Max(), 1.0);
  const Eigen::Vector3d got = model->Solve(RhoPrime(f.camera, f.a, s));
  // Closed form: ρ′ = Hσ exactly, so σ̂ = H⁻¹ρ′ = σ up to round-off amplified by cond(H).
  EXPECT_LT((got - sigma).norm(), 1e-9) << "cond(H) = " << model->condition_number();
  // A perfect white has ρ′ = (1,1,1) by the row normalisation of H (eq. 6's division).
  EXPECT_LT((RhoPrime(f.camera, f.a, spectral::Spectrum::Constant(1.0)) -
             model->IlluminantRgb()).norm(), 1e-12);
}

// ΔE00 between a reflectance and its estimate under an illuminant (CIELAB relative to it).
double DeltaE(const spectral::Spectrum& s, const spectral::Spectrum& est,
              const spectral::Spectrum& e, const spectral::Cmfs& cmfs) {
  const spectral::Xyz w = spectral::WhitePoint(e, cmfs);
  return spectral::DeltaE2000(spectral::XyzToLab(spectral::ReflectanceToXyz(s, e, cmfs), w),
                              spectral::XyzToLab(spectral::ReflectanceToXyz(est, e, cmfs), w));
}

TEST(ReflectanceTest, ColorCheckerThroughCanon5DMarkIIUnderAMatchesTheThreeChannelFloor) {
  const Fixture f = Load();
  auto model = ReflectanceModel::Create(f.camera, f.a, f.basis);
  ASSERT_TRUE(model.ok()) << model.error().ToString();
  auto cc = spectral::LoadReflectanceSet("colorchecker");
  ASSERT_TRUE(cc.ok()) << cc.error().ToString();
  double de_a = 0, de_d65 = 0, de_proj_a = 0, de_proj_d65 = 0, rmse = 0;
  for (size_t k = 0; k < cc->size(); ++k) {
    const spectral::Spectrum& s = cc->at(k);
    const Eigen::Vector3d sigma = model->Solve(RhoPrime(f.camera, f.a, s));
    ASSERT_TRUE(sigma.allFinite());
    const spectral::Spectrum est = FromSigma(f.basis, sigma);
    const spectral::Spectrum proj = Reconstruct(f.basis, ProjectOntoBasis(f.basis, s));
    de_a += DeltaE(s, est, f.a, f.cmfs);
    de_d65 += DeltaE(s, est, f.d65, f.cmfs);
    de_proj_a += DeltaE(s, proj, f.a, f.cmfs);
    de_proj_d65 += DeltaE(s, proj, f.d65, f.cmfs);
    double e2 = 0;
    for (int l = 0; l < kN; ++l) e2 += (est[l] - s[l]) * (est[l] - s[l]);
    rmse += std::sqrt(e2 / kN);
  }
  const double n = static_cast<double>(cc->size());
  std::printf("ColorChecker via %s under A: mean dE00 %.3f under A, %.3f under D65; "
              "L2 projection %.3f / %.3f; spectral RMSE %.4f; cond(H) %.1f\n",
              f.camera.name.c_str(), de_a / n, de_d65 / n, de_proj_a / n, de_proj_d65 / n,
              rmse / n, model->condition_number());
  // METHOD.md: about ΔE00 1 under the capture illuminant and 2.5–2.9 under D65 for a
  // 3-basis model from RGB under A.  Bounds: 1.5 and 3.5 (the measured figures plus margin
  // for the basis set differing from the paper's).
  EXPECT_LT(de_a / n, 1.5);
  EXPECT_LT(de_d65 / n, 3.5);
}

TEST(ReflectanceTest, NarrowLedLineIsRegularisedToTheBasisGreyOfTheMeasuredLevel) {
  const Fixture f = Load();
  // A 5-nm-wide line at 550 nm: one sample of the 5 nm grid.  Every channel then measures
  // only Ŝ(550 nm), so H has rank 1.
  spectral::Spectrum line;
  line[30] = 1.0;
  auto model = ReflectanceModel::Create(f.camera, line, f.basis);
  ASSERT_TRUE(model.ok()) << model.error().ToString();
  EXPECT_TRUE(model->regularised());
  EXPECT_TRUE(std::isfinite(model->condition_number()));
  EXPECT_GT(model->condition_number(), 1e4);
  std::printf("single 550 nm line: cond(H) = %.3g, lambda = %.3g\n", model->condition_number(),
              model->regularisation_lambda());
  EXPECT_TRUE(model->SolveMatrix().allFinite());
  // A 50 % grey seen through the line: ρ′ = 0.5 in every channel.
  const Eigen::Vector3d sigma = model->Solve(Eigen::Vector3d::Constant(0.5));
  ASSERT_TRUE(sigma.allFinite());
  const spectral::Spectrum s = FromSigma(f.basis, sigma);
  // What was measured is honoured: Ŝ(550) = 0.5 within 0.01 (λ is tiny next to the
  // measured direction); the rest is filled with the basis's own grey, i.e. the L2
  // projection of a flat 0.5 rescaled to Ŝ(550): equal within 0.01 at every λ.
  EXPECT_NEAR(s[30], 0.5, 0.01);
  const spectral::Spectrum grey =
      Reconstruct(f.basis, ProjectOntoBasis(f.basis, spectral::Spectrum::Constant(0.5)));
  for (int l = 0; l < kN; ++l) EXPECT_NEAR(s[l], grey[l] * 0.5 / grey[30], 0.01) << l;
  // An impossible measurement still gives a physical spectrum (bounds tolerance 1e-9).
  const spectral::Spectrum wild = FromSigma(f.basis, model->Solve(Eigen::Vector3d(4, -2, 9)));
  EXPECT_GE(wild.Min(), -0.15 - 1e-9);  // the default bound_tolerance, plus round-off
  EXPECT_LE(wild.Max(), 1.15 + 1e-9);
}

TEST(ReflectanceTest, OverlappingChannelsAreRegularisedFiniteAndBounded) {
  const Fixture f = Load();
  // Three nearly identical broad channels (peaks 1 nm apart): cond(H) explodes.
  spectral::CameraSensitivities cam;
  cam.name = "overlapping";
  for (int i = 0; i < 3; ++i) {
    for (int l = 0; l < kN; ++l) {
      const double wl = 400.0 + 5.0 * l;
      cam.rgb[static_cast<size_t>(i)][l] = std::exp(-std::pow((wl - 549.0 - i) / 60.0, 2));
    }
  }
  auto model = ReflectanceModel::Create(cam, f.a, f.basis);
  ASSERT_TRUE(model.ok()) << model.error().ToString();
  EXPECT_TRUE(model->regularised());
  EXPECT_GT(model->condition_number(), 1e4);
  std::printf("overlapping channels: cond(H) = %.3g\n", model->condition_number());
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-0.5, 1.5);
  for (int t = 0; t < 200; ++t) {
    const Eigen::Vector3d rho(u(rng), u(rng), u(rng));
    const Eigen::Vector3d sigma = model->Solve(rho);
    ASSERT_TRUE(sigma.allFinite());
    const spectral::Spectrum s = FromSigma(f.basis, sigma);
    EXPECT_GE(s.Min(), -0.15 - 1e-9);  // the default bound_tolerance, plus round-off
    EXPECT_LE(s.Max(), 1.15 + 1e-9);
  }
}

TEST(ReflectanceTest, OutOfGamutMeasurementGivesTheBoundedLeastSquaresOptimum) {
  const Fixture f = Load();
  auto model = ReflectanceModel::Create(f.camera, f.a, f.basis);
  ASSERT_TRUE(model.ok());
  // A saturated red brighter than white in R: the plain inverse leaves [0, 1].
  const Eigen::Vector3d rho(1.6, 0.05, 0.02);
  const spectral::Spectrum plain = FromSigma(f.basis, model->SolveMatrix() * rho);
  ASSERT_TRUE(plain.Min() < -0.15 || plain.Max() > 1.15);
  const Eigen::Vector3d sigma = model->Solve(rho);
  const spectral::Spectrum s = FromSigma(f.basis, sigma);
  EXPECT_GE(s.Min(), -0.15 - 1e-9);  // feasible to round-off
  EXPECT_LE(s.Max(), 1.15 + 1e-9);
  // Optimality: no feasible point nearby fits ‖Hσ − ρ′‖ better (convex problem, so a local
  // optimum is the global one).  Perturbations of 1e-3 in σ, 3000 tries.
  const auto objective = [&](const Eigen::Vector3d& x) { return (model->H() * x - rho).squaredNorm(); };
  const double best = objective(sigma);
  std::mt19937 rng(11);
  std::normal_distribution<double> g(0.0, 1e-3);
  int feasible = 0;
  for (int t = 0; t < 3000; ++t) {
    const Eigen::Vector3d x = sigma + Eigen::Vector3d(g(rng), g(rng), g(rng));
    const spectral::Spectrum sx = FromSigma(f.basis, x);
    if (sx.Min() < -0.15 || sx.Max() > 1.15) continue;
    ++feasible;
    EXPECT_GE(objective(x), best - 1e-12);
  }
  EXPECT_GT(feasible, 10);
}

TEST(ReflectanceTest, ActiveSetStepMeetsTheKktConditionsOnRandomOutOfBoundsData) {
  const Fixture f = Load();
  BasisMatrix b;
  for (int l = 0; l < kN; ++l) {
    for (int c = 0; c < 3; ++c) b(l, c) = f.basis.functions[static_cast<size_t>(c)][l];
  }
  std::mt19937 rng(17);
  std::normal_distribution<double> g(0.0, 3.0);
  const Eigen::Matrix3d q = Eigen::Matrix3d::Identity();  // min ½‖σ − c‖²: projection of c
  int active_cases = 0;
  for (int t = 0; t < 100; ++t) {
    const Eigen::Vector3d c(g(rng), g(rng), g(rng));
    const BoundedQpResult r = SolveBoundedQp(q, c, b, 0.0, 1.0, Eigen::Vector3d::Zero());
    ASSERT_TRUE(r.converged) << "t = " << t << " c = " << c.transpose() << " sigma = "
                             << r.sigma.transpose() << " iterations " << r.iterations
                             << " S range " << (b * r.sigma).minCoeff() << " "
                             << (b * r.sigma).maxCoeff();
    const Eigen::Matrix<double, kN, 1> s = b * r.sigma;
    EXPECT_GE(s.minCoeff(), -1e-9);  // feasible to the solver's 1e-10 tolerance
    EXPECT_LE(s.maxCoeff(), 1.0 + 1e-9);
    // KKT, checked independently of the solver's multipliers: the gradient σ − c must be a
    // non-negative combination of the active constraints' normals (a_i = B_λ for Ŝ(λ) ≥ 0,
    // −B_λ for Ŝ(λ) ≤ 1).  Non-negative least squares over those normals must leave no
    // residual; solved here by brute force over subsets of ≤ 3 active constraints.
    std::vector<Eigen::Vector3d> normals;
    for (int l = 0; l < kN; ++l) {
      if (std::abs(s(l)) < 1e-8) normals.push_back(b.row(l).transpose());
      if (std::abs(s(l) - 1.0) < 1e-8) normals.push_back(-b.row(l).transpose());
    }
    const Eigen::Vector3d grad = r.sigma - c;
    if (normals.empty()) {
      EXPECT_LT(grad.norm(), 1e-9);
      continue;
    }
    ++active_cases;
    double best = grad.norm();
    const size_t m = normals.size();
    for (size_t i = 0; i < m; ++i) {
      for (size_t j = i; j < m; ++j) {
        for (size_t k = j; k < m; ++k) {
          Eigen::Matrix3d a;
          a << normals[i], normals[j], normals[k];
          const Eigen::Vector3d mu = a.completeOrthogonalDecomposition().solve(grad);
          if (mu.minCoeff() < -1e-9) continue;
          best = std::min(best, (a * mu - grad).norm());
        }
      }
    }
    EXPECT_LT(best, 1e-8 * (1.0 + c.norm())) << "t = " << t;
  }
  EXPECT_GT(active_cases, 50);
}

TEST(ReflectanceTest, NanOrInfInTheMeasurementNeverReachesTheOutput) {
  const Fixture f = Load();
  auto model = ReflectanceModel::Create(f.camera, f.a, f.basis);
  ASSERT_TRUE(model.ok());
  EXPECT_TRUE(model->Solve(Eigen::Vector3d(NAN, 0.5, 0.5)).allFinite());
  EXPECT_TRUE(model->Solve(Eigen::Vector3d(0.5, INFINITY, 0.5)).allFinite());
  EXPECT_TRUE(model->Solve(Eigen::Vector3d(1e300, -1e300, 1e300)).allFinite());
}

TEST(ReflectanceTest, BadModelInputsAreClearErrors) {
  const Fixture f = Load();
  EXPECT_FALSE(ReflectanceModel::Create(f.camera, spectral::Spectrum(), f.basis).ok());
  spectral::Spectrum neg = f.a;
  neg[3] = -1.0;
  EXPECT_FALSE(ReflectanceModel::Create(f.camera, neg, f.basis).ok());
  spectral::CameraSensitivities blind = f.camera;
  blind.rgb[2] = spectral::Spectrum();
  auto r = ReflectanceModel::Create(blind, f.a, f.basis);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().where.find("channel B"), std::string::npos) << r.error().ToString();
}

}  // namespace
}  // namespace impasto::estimator
