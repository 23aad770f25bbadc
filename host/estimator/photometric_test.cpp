// The photometric core against closed forms: subset pseudo-inverses, flat-field units,
// normals and ρ′ on rendered stacks with known truth, highlight rejection, near lights.
#include <cmath>

#include <gtest/gtest.h>

#include <Eigen/Dense>

#include "estimator/estimator_test_util.h"
#include "estimator/light_solver.h"
#include "estimator/photometric.h"
#include "estimator/refine.h"
#include "estimator/reflectance.h"
#include "estimator/selection.h"

namespace impasto::estimator {
namespace {

using testing_util::BoothLights;
using testing_util::CompareNormals;
using testing_util::RenderStack;
using testing_util::RunPass;
using testing_util::SynthOptions;

std::vector<Eigen::Vector3f> ToFloat(const std::vector<Eigen::Vector3d>& v) {
  std::vector<Eigen::Vector3f> out;
  for (const auto& d : v) out.push_back(d.normalized().cast<float>());
  return out;
}

TEST(SubsetSolver, PseudoInverseMatchesNormalEquationsForEverySubset) {
  const auto dirs = ToFloat(BoothLights(45.0));
  SubsetSolver solver(dirs, SubsetSolver::Fill::kEager);
  ASSERT_TRUE(solver.cached());
  const Eigen::Vector3f truth(0.3f, -0.2f, 0.8f);
  int checked = 0;
  for (uint32_t mask = 0; mask < 512; ++mask) {
    uint8_t flags[9];
    for (int j = 0; j < 9; ++j) flags[j] = (mask >> j) & 1u;
    const SubsetSolve& s = solver.Get(mask, flags);
    if (!s.solvable) continue;
    // b = Σ pinv_j (l_j·truth) must give back truth exactly (consistent data), and the hat
    // matrix trace equals the rank, 3.  Tolerance: float round-off, 1e-5.
    Eigen::Vector3f b = Eigen::Vector3f::Zero();
    float trace = 0.0f;
    for (int j = 0; j < 9; ++j) {
      const float g = dirs[static_cast<size_t>(j)].dot(truth);
      for (int r = 0; r < 3; ++r) b(r) += s.pinv[static_cast<size_t>(r * 9 + j)] * g;
      trace += s.hat[static_cast<size_t>(j)];
    }
    EXPECT_LT((b - truth).norm(), 1e-5f) << "mask " << mask;
    EXPECT_NEAR(trace, 3.0f, 1e-5f) << "mask " << mask;
    ++checked;
  }
  EXPECT_GT(checked, 400);
}

TEST(SubsetSolver, SqrtCondOfBoothRigMatchesClosedForm) {
  // TOP + 8 azimuths at incidence t: LᵀL = diag(4 sin²t, 4 sin²t, 1 + 8 cos²t), so at 45°
  // √cond = √(5 / 2) (METHOD.md §2 rig).  Tolerance 1e-5 (float).
  const auto dirs = ToFloat(BoothLights(45.0));
  SubsetSolver solver(dirs, SubsetSolver::Fill::kEager);
  uint8_t all[9] = {1, 1, 1, 1, 1, 1, 1, 1, 1};
  EXPECT_NEAR(solver.Get(511, all).sqrt_cond, std::sqrt(2.5), 1e-5);
}

TEST(SubsetSolver, UncachedPathAgreesWithCache) {
  std::vector<Eigen::Vector3d> many;
  for (int k = 0; k < 20; ++k) {
    const double a = k * 0.7, t = 0.3 + 0.02 * k;
    many.emplace_back(std::sin(t) * std::cos(a), std::sin(t) * std::sin(a), std::cos(t));
  }
  const auto dirs = ToFloat(many);
  SubsetSolver big(dirs, SubsetSolver::Fill::kEager);
  EXPECT_FALSE(big.cached());
  std::vector<uint8_t> flags(20, 1);
  flags[3] = 0;
  const SubsetSolve& s = big.Get(0, flags.data());
  ASSERT_TRUE(s.solvable);
  // Against Eigen's dense least squares on the same 19 lights (1e-4: float storage).
  Eigen::MatrixXd l(19, 3);
  int r = 0;
  for (int j = 0; j < 20; ++j) if (flags[static_cast<size_t>(j)]) l.row(r++) = dirs[static_cast<size_t>(j)].cast<double>();
  const Eigen::MatrixXd pinv = (l.transpose() * l).inverse() * l.transpose();
  r = 0;
  for (int j = 0; j < 20; ++j) {
    if (!flags[static_cast<size_t>(j)]) continue;
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(s.pinv[static_cast<size_t>(k * 20 + j)], pinv(k, r), 1e-4);
    ++r;
  }
}

TEST(Photometric, FlatPatchGivesAlbedoInWhiteBoardUnits) {
  // Eq. (6): a flat patch of reflectance a under a board of reflectance 0.99 gives ρ′ = a.
  // Tolerance 2e-4: 16-bit quantisation of frames and board (≈ 1/40000 each).
  SynthOptions o;
  o.normal = [](int, int) { return Eigen::Vector3d(0, 0, 1); };
  const auto stack = RenderStack(o);
  EstimatorOptions opt;
  auto run = RunPass(stack, opt);
  ASSERT_TRUE(run.ok()) << run.error().ToString();
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(run->rho.at(5, 7, c), o.albedo(c), 2e-4);
  EXPECT_NEAR(run->archive.normal_x.at(5, 7), 0.0, 1e-4);
  EXPECT_NEAR(run->archive.confidence.at(5, 7), 1.0, 1e-3);
  EXPECT_EQ(run->quality.kept_count.at(5, 7), 9);
}

TEST(Photometric, LambertianCapRecoveredByEveryMethod) {
  // Noise-free Lambertian data: every selection must reproduce the normals to quantisation
  // level (< 0.05°, 16-bit codes at 40000 full scale give ~1e-4 relative error).
  imaging::ImageF truth;
  const auto stack = RenderStack(SynthOptions{}, &truth);
  for (Selection sel : {Selection::kNone, Selection::kPaperRule, Selection::kRobust}) {
    EstimatorOptions opt;
    opt.selection = sel;
    auto run = RunPass(stack, opt);
    ASSERT_TRUE(run.ok());
    const auto st = CompareNormals(run->archive, truth);
    EXPECT_LT(st.mean_deg, 0.05) << static_cast<int>(sel);
    EXPECT_EQ(st.invalid, 0);
  }
}

TEST(Photometric, RobustRejectsHighlightThatBiasesPlainLeastSquares) {
  // A strong, narrow varnish lobe (β = 3, γ = 0.05): plain least squares is pulled toward the
  // highlight lamp; the robust rule drops it.  Bounds measured on this stack and fixed with
  // a margin: robust mean < 0.3°, mean and worst pixel < 0.6× kNone's.
  SynthOptions o;
  o.beta = 3.0;
  o.gamma_rad = 0.05;
  o.exposure_codes = 12000.0;  // keep highlights below clipping
  imaging::ImageF truth;
  const auto stack = RenderStack(o, &truth);
  EstimatorOptions none;
  none.selection = Selection::kNone;
  EstimatorOptions robust;
  auto a = RunPass(stack, none);
  auto b = RunPass(stack, robust);
  ASSERT_TRUE(a.ok() && b.ok());
  const auto ea = CompareNormals(a->archive, truth);
  const auto eb = CompareNormals(b->archive, truth);
  EXPECT_LT(eb.mean_deg, 0.3);
  EXPECT_LT(eb.mean_deg, 0.6 * ea.mean_deg) << "none " << ea.mean_deg << " robust " << eb.mean_deg;
  // Samples whose lobe is below the rejection threshold stay in: the worst pixel improves less.
  EXPECT_LT(eb.max_deg, 0.6 * ea.max_deg) << "none " << ea.max_deg << " robust " << eb.max_deg;
}

TEST(Photometric, NearLightsWithBoardRecoverNormals) {
  // Lamps 150 mm from a 64 mm canvas: directions vary by up to ~12° across it.  With the
  // near-light model (tiles small enough that directions vary < 0.02° within one) the error
  // stays near quantisation level (< 0.1°); treating the lamps as distant is far worse (> 2°).
  SynthOptions o;
  o.width = o.height = 64;
  o.near = true;
  o.lamp_distance_mm = 150.0;
  o.pixel_pitch_mm = 1.0;
  imaging::ImageF truth;
  auto stack = RenderStack(o, &truth);
  EstimatorOptions opt;
  auto near = RunPass(stack, opt);
  ASSERT_TRUE(near.ok());
  const auto en = CompareNormals(near->archive, truth);
  EXPECT_LT(en.mean_deg, 0.1);
  stack.pixel_pitch_mm = 0.0;  // geometry unknown: distant model
  auto far = RunPass(stack, opt);
  ASSERT_TRUE(far.ok());
  EXPECT_GT(CompareNormals(far->archive, truth).mean_deg, 2.0);
}

TEST(Photometric, NoWhiteBoardDividesByLampIntensity) {
  // DiLiGenT convention: no board, frames divided by rgb_intensity.  Scaling one lamp by
  // (2, 3, 4) and declaring it must leave the normals unchanged (< 0.05°).
  SynthOptions o;
  o.with_white = false;
  o.exposure_codes = 15000.0;
  imaging::ImageF truth;
  auto stack = RenderStack(o, &truth);
  for (int y = 0; y < o.height; ++y)
    for (int x = 0; x < o.width; ++x)
      for (int c = 0; c < 3; ++c) {
        auto& v = stack.frames[2].image.at(x, y, c);
        v = static_cast<uint16_t>(std::min(65535.0, v * (2.0 + c)));
      }
  stack.frames[2].lamp.rgb_intensity = {2.0, 3.0, 4.0};
  EstimatorOptions opt;
  auto run = RunPass(stack, opt);
  ASSERT_TRUE(run.ok());
  EXPECT_LT(CompareNormals(run->archive, truth).mean_deg, 0.05);
}

TEST(Photometric, NoWhiteBoardPutsRhoPrimeInFullScaleUnits) {
  // Without a board, I′ = (I − D) / (rgb_intensity · (white_level − black_level)), so a
  // Lambertian pixel of camera-RGB albedo a exposed at E codes has ρ′_c = a_c · E / range
  // (closed form).  Tolerance 0.5 %: 16-bit quantisation of ≥ 2000-code samples is < 0.03 %,
  // the rest is float round-off; raw codes (the old behaviour) would be off by 65279×.
  SynthOptions o;
  o.with_white = false;
  o.black_level = 256.0;
  o.exposure_codes = 40000.0;
  auto stack = RenderStack(o, nullptr);
  auto run = RunPass(stack, EstimatorOptions{});
  ASSERT_TRUE(run.ok());
  const double scale = o.exposure_codes / (o.white_level - o.black_level);
  int checked = 0;
  for (int y = 0; y < o.height; ++y)
    for (int x = 0; x < o.width; ++x) {
      if (run->archive.confidence.at(x, y) <= 0.0f) continue;
      for (int c = 0; c < 3; ++c) {
        EXPECT_NEAR(run->rho.at(x, y, c), o.albedo(c) * scale, 5e-3 * o.albedo(c) * scale)
            << "pixel " << x << "," << y << " channel " << c;
      }
      ++checked;
    }
  EXPECT_GT(checked, o.width * o.height / 2);
}

TEST(Photometric, BoundedSolveOnlyWhenOutsideTheModelsOwnBounds) {
  // Regression: the pass pre-checked Ŝ against [−0.02, 1.02] while Solve bounds at
  // [−0.15, 1.15], so pixels in between went through Solve only to get M ρ′ back.  A σ with
  // Ŝ in that band must skip the bounded solve (σ = Mρ′ within 1e-4, float round-off); a ρ′
  // far above white must take it (σ = Solve(ρ′) within 1e-4).
  auto cam = spectral::LoadCamera(spectral::kDefaultCamera);
  auto ill = spectral::LoadIlluminant("A");
  auto basis = DefaultBasis();
  if (!cam.ok() || !ill.ok() || !basis.ok()) GTEST_SKIP() << "spectral tables not available";
  auto model = ReflectanceModel::Create(*cam, *ill, *basis);
  ASSERT_TRUE(model.ok());
  ReflectanceStep refl;
  refl.solve = model->SolveMatrix().cast<float>();
  refl.h = model->H().cast<float>();
  refl.check_lo = static_cast<float>(-model->bound_tolerance());
  refl.check_hi = static_cast<float>(model->max_reflectance() + model->bound_tolerance());
  Eigen::Matrix<double, spectral::kNumSamples, 3> b;
  for (int i = 0; i < spectral::kNumSamples; ++i) {
    for (int k = 0; k < 3; ++k) b(i, k) = basis->functions[static_cast<size_t>(k)][i];
    refl.check_rows.emplace_back(b.row(i).transpose().cast<float>());
  }
  refl.model = &*model;
  refl.bounded = [](const void* m, const Eigen::Vector3d& rho) {
    return static_cast<const ReflectanceModel*>(m)->Solve(rho);
  };
  // Grey plus the third component until Ŝ dips to −0.08 (inside Solve's bounds only).
  const Eigen::Vector3d grey = model->SolveMatrix() * Eigen::Vector3d::Constant(0.5);
  double lo_k = 0.0, hi_k = 100.0;
  for (int it = 0; it < 60; ++it) {
    const double k = 0.5 * (lo_k + hi_k);
    const Eigen::VectorXd sk = b * (grey + k * Eigen::Vector3d::UnitZ());
    (sk.minCoeff() >= -0.08 && sk.maxCoeff() <= 1.08 ? lo_k : hi_k) = k;
  }
  const Eigen::Vector3d sigma_band = grey + lo_k * Eigen::Vector3d::UnitZ();
  const Eigen::VectorXd s_band = b * sigma_band;
  ASSERT_TRUE(s_band.minCoeff() < -0.02 || s_band.maxCoeff() > 1.02) << "test colour not in the band";
  auto solve = [&](const Eigen::Vector3d& rho) {
    PixelSamples ps{};
    PixelResult r;
    r.valid = true;
    r.kept = 1;
    r.kept_flags[0] = 1;
    for (int c = 0; c < 3; ++c) ps.f[0][c] = static_cast<float>(rho(c));
    SolveReflectance(SelectionParams{}, {Eigen::Vector3f::UnitZ()}, 1, refl, ps, r);
    return r;
  };
  const PixelResult in_band = solve(model->H() * sigma_band);
  EXPECT_FALSE(in_band.bounded);
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(in_band.sigma[k], sigma_band(k), 1e-4);
  const Eigen::Vector3d bright = Eigen::Vector3d::Constant(1.6);
  const PixelResult out = solve(bright);
  EXPECT_TRUE(out.bounded);
  const Eigen::Vector3d expect = model->Solve(bright);
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(out.sigma[k], expect(k), 1e-4);
}

TEST(Photometric, RefinementWithTheTrueLobeKeepsHighlightPixelsAccurate) {
  // Explaining the highlight with the true lobe (eq. 10) instead of dropping it must not make
  // those pixels worse: mean error after ≤ before + 0.05° (noise-free, 16-bit quantisation).
  SynthOptions o;
  o.beta = 1.0;
  o.gamma_rad = 0.1;
  o.exposure_codes = 20000.0;
  imaging::ImageF truth;
  const auto stack = RenderStack(o, &truth);
  EstimatorOptions opt;
  auto run = RunPass(stack, opt);
  ASSERT_TRUE(run.ok());
  const auto before = CompareNormals(run->archive, truth);
  auto setup = FlatFieldSetup::Create(stack, opt);
  ASSERT_TRUE(setup.ok());
  archive::SpecularLobe lobe;
  lobe.present = true;
  lobe.gamma_rad = o.gamma_rad;
  lobe.beta = o.beta;
  lobe.refractive_index = o.refractive_index;
  auto rc = RefineWithSpecular(*setup, ResolveSelection(opt), ReflectanceStep{}, lobe, 1, run->archive,
                               run->quality);
  ASSERT_TRUE(rc.ok()) << rc.error().ToString();
  EXPECT_GT(rc->candidates, 0);
  const auto after = CompareNormals(run->archive, truth);
  EXPECT_LE(after.mean_deg, before.mean_deg + 0.05) << "refined " << rc->refined;
  EXPECT_TRUE(testing_util::AllFinite(run->archive));
}

TEST(Photometric, ThreadCountDoesNotChangeResults) {
  SynthOptions o;
  o.width = 80;
  o.height = 70;
  o.read_noise_codes = 30.0;
  o.beta = 1.0;
  const auto stack = RenderStack(o);
  EstimatorOptions one;
  one.threads = 1;
  EstimatorOptions two;
  two.threads = 2;
  auto a = RunPass(stack, one);
  auto b = RunPass(stack, two);
  ASSERT_TRUE(a.ok() && b.ok());
  for (size_t i = 0; i < a->archive.normal_x.samples().size(); ++i) {
    ASSERT_EQ(a->archive.normal_x.samples()[i], b->archive.normal_x.samples()[i]);
    ASSERT_EQ(a->archive.confidence.samples()[i], b->archive.confidence.samples()[i]);
  }
}

}  // namespace
}  // namespace impasto::estimator
