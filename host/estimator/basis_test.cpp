// Tests of the PCA basis (§4.1): recovery of a known span, the variance shares, the sign
// convention of the paper's Fig. 11, and how well 3 components reproduce the ColorChecker.
#include "estimator/basis.h"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>

#include <unistd.h>

#include <Eigen/Dense>
#include <gtest/gtest.h>

#include "estimator/basis_io.h"
#include "spectral/library.h"

namespace impasto::estimator {
namespace {

constexpr int kN = spectral::kNumSamples;

Eigen::Matrix<double, kN, 3> AsMatrix(const Basis& b) {
  Eigen::Matrix<double, kN, 3> m;
  for (int l = 0; l < kN; ++l) {
    for (int c = 0; c < 3; ++c) m(l, c) = b.functions[static_cast<size_t>(c)][l];
  }
  return m;
}

// Three orthonormal spectra (Gram–Schmidt of 1, a ramp and a bump), and a set of 40 random
// non-negative-weight combinations of them.
spectral::SpectralTable SyntheticSet(Eigen::Matrix<double, kN, 3>* truth) {
  Eigen::Matrix<double, kN, 3> raw;
  for (int l = 0; l < kN; ++l) {
    const double t = l / (kN - 1.0);
    raw(l, 0) = 1.0;
    raw(l, 1) = t;
    raw(l, 2) = std::exp(-std::pow((t - 0.6) / 0.15, 2));
  }
  Eigen::HouseholderQR<Eigen::Matrix<double, kN, 3>> qr(raw);
  *truth = qr.householderQ() * Eigen::Matrix<double, kN, 3>::Identity();
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0.05, 1.0);
  std::vector<std::string> names;
  std::vector<spectral::Spectrum> spectra;
  for (int i = 0; i < 40; ++i) {
    const Eigen::Matrix<double, kN, 1> s = *truth * Eigen::Vector3d(u(rng), u(rng), u(rng));
    spectral::Spectrum sp;
    for (int l = 0; l < kN; ++l) sp[l] = s(l);
    spectra.push_back(sp);
    names.push_back("mix" + std::to_string(i));
  }
  return spectral::SpectralTable("synthetic", names, spectra, {});
}

TEST(BasisTest, PcaRecoversTheSpanOfThreeKnownOrthonormalSpectraExactly) {
  Eigen::Matrix<double, kN, 3> truth;
  const spectral::SpectralTable set = SyntheticSet(&truth);
  auto basis = BuildPcaBasis({&set}, 3);
  ASSERT_TRUE(basis.ok()) << basis.error().ToString();
  const Eigen::Matrix<double, kN, 3> b = AsMatrix(*basis);
  // Orthonormal columns (tolerance: round-off of a 61×3 product, 1e-12).
  EXPECT_LT((b.transpose() * b - Eigen::Matrix3d::Identity()).norm(), 1e-12);
  // The largest principal angle between the spans: sin θ_max = ‖(I − BBᵀ)T‖₂.  Exact data
  // of rank 3 leaves only round-off, so θ_max < 1e-9 rad (the brief's tolerance).
  const Eigen::Matrix<double, kN, 3> residual = truth - b * (b.transpose() * truth);
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(residual);
  EXPECT_LT(std::asin(std::min(1.0, svd.singularValues()(0))), 1e-9);
  // Rank 3: the three components hold all of Σ‖S‖² (tolerance 1e-12, round-off).
  const auto& v = basis->variance_fraction;
  EXPECT_NEAR(v[0] + v[1] + v[2], 1.0, 1e-12);
  EXPECT_GE(v[0], v[1]);
  EXPECT_GE(v[1], v[2]);
  // Sign convention: each component sums positive over λ.
  for (int c = 0; c < 3; ++c) EXPECT_GT(b.col(c).sum(), 0.0) << "component " << c;
}

TEST(BasisTest, RealSetsGiveDescendingSharesAndAPositiveFirstComponentAsInFig11) {
  auto basis = DefaultBasis();
  ASSERT_TRUE(basis.ok()) << basis.error().ToString();
  const auto& v = basis->variance_fraction;
  EXPECT_GT(v[0], v[1]);
  EXPECT_GT(v[1], v[2]);
  EXPECT_GT(v[2], 0.0);
  // Real reflectances are not of rank 3: the shares sum below 1 (but 3 components of an
  // uncentred set of smooth spectra hold well over 95 % of the energy).
  EXPECT_LE(v[0] + v[1] + v[2], 1.0);
  EXPECT_GT(v[0] + v[1] + v[2], 0.95);
  // Without mean removal the first component is the set's mean-like shape: positive at
  // every wavelength (the paper's Fig. 11), not just in sum.
  EXPECT_GT(basis->functions[0].Min(), 0.0);
  std::printf("default basis: variance fractions %.6f %.6f %.6f (sum %.6f)\n", v[0], v[1], v[2],
              v[0] + v[1] + v[2]);
}

TEST(BasisTest, ColorCheckerProjectionErrorOfTheDefaultBasisIsBounded) {
  auto basis = DefaultBasis();
  ASSERT_TRUE(basis.ok()) << basis.error().ToString();
  auto cc = spectral::LoadReflectanceSet("colorchecker");
  ASSERT_TRUE(cc.ok()) << cc.error().ToString();
  double sum = 0.0, worst = 0.0;
  for (const spectral::Spectrum& s : cc->spectra()) {
    const spectral::Spectrum r = Reconstruct(*basis, ProjectOntoBasis(*basis, s));
    double e2 = 0.0;
    for (int l = 0; l < kN; ++l) e2 += (r[l] - s[l]) * (r[l] - s[l]);
    const double rmse = std::sqrt(e2 / kN);
    sum += rmse;
    worst = std::max(worst, rmse);
  }
  const double mean = sum / static_cast<double>(cc->size());
  std::printf("ColorChecker (N Ohta) 3-basis projection RMSE: mean %.4f, max %.4f\n", mean,
              worst);
  // Measured here: 0.0343 mean, 0.0708 max (reflectance units).  Bounds 0.045 / 0.09: a
  // basis that lost its third component or its sign would exceed them (S_0 alone: ~0.08).
  EXPECT_LT(mean, 0.045);
  EXPECT_LT(worst, 0.09);
}

TEST(BasisTest, ProjectionOfASpectrumInTheSpanIsExact) {
  Eigen::Matrix<double, kN, 3> truth;
  const spectral::SpectralTable set = SyntheticSet(&truth);
  auto basis = BuildPcaBasis({&set}, 3);
  ASSERT_TRUE(basis.ok());
  const spectral::Spectrum s = set.at(5);
  const spectral::Spectrum r = Reconstruct(*basis, ProjectOntoBasis(*basis, s));
  for (int l = 0; l < kN; ++l) EXPECT_NEAR(r[l], s[l], 1e-12) << "sample " << l;  // round-off
}

TEST(BasisTest, BadInputsAreClearErrors) {
  Eigen::Matrix<double, kN, 3> truth;
  const spectral::SpectralTable set = SyntheticSet(&truth);
  EXPECT_FALSE(BuildPcaBasis({&set}, 0).ok());
  EXPECT_FALSE(BuildPcaBasis({&set}, 4).ok());
  EXPECT_FALSE(BuildPcaBasis({}, 3).ok());
  EXPECT_FALSE(BuildPcaBasis({nullptr}, 3).ok());
  // Rank 1: every spectrum the same shape, so components 2 and 3 are undetermined.
  const spectral::SpectralTable flat("flat", {"a", "b", "c"},
                                     {spectral::Spectrum::Constant(0.5),
                                      spectral::Spectrum::Constant(0.2),
                                      spectral::Spectrum::Constant(0.9)}, {});
  auto r = BuildPcaBasis({&flat}, 3);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, ErrorCode::kNumerical);
  EXPECT_TRUE(BuildPcaBasis({&flat}, 1).ok());
  spectral::Spectrum bad = spectral::Spectrum::Constant(0.3);
  bad[10] = NAN;
  const spectral::SpectralTable nan_set("nanset", {"patch7"}, {bad}, {});
  auto n = BuildPcaBasis({&nan_set}, 1);
  ASSERT_FALSE(n.ok());
  EXPECT_NE(n.error().where.find("patch7"), std::string::npos) << n.error().ToString();
}

TEST(BasisTest, BasisFileRoundTripsBitExactAndDetectsEdits) {
  Eigen::Matrix<double, kN, 3> truth;
  const spectral::SpectralTable set = SyntheticSet(&truth);
  auto basis = BuildPcaBasis({&set}, 3);
  ASSERT_TRUE(basis.ok());
  const auto dir = std::filesystem::temp_directory_path() /
                   ("impasto_basis_test_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const auto path = dir / "basis.csv";
  ASSERT_TRUE(WriteBasisCsv(*basis, path).ok());
  auto back = LoadBasisCsv(path);
  ASSERT_TRUE(back.ok()) << back.error().ToString();
  for (int c = 0; c < 3; ++c) {
    for (int l = 0; l < kN; ++l) {
      EXPECT_EQ(back->functions[static_cast<size_t>(c)][l],
                basis->functions[static_cast<size_t>(c)][l]);  // %.17g round-trips exactly
    }
    EXPECT_EQ(back->variance_fraction[static_cast<size_t>(c)],
              basis->variance_fraction[static_cast<size_t>(c)]);
  }
  { std::ofstream(path, std::ios::app) << "# edited\n"; }
  auto edited = LoadBasisCsv(path);
  ASSERT_FALSE(edited.ok());
  EXPECT_NE(edited.error().message.find("checksum"), std::string::npos);
  std::filesystem::remove_all(dir);
}

TEST(BasisTest, CommittedDefaultBasisFileMatchesTheBuiltBasis) {
  auto built = DefaultBasis();
  ASSERT_TRUE(built.ok()) << built.error().ToString();
  auto file = LoadBasisCsv(DefaultBasisPath());
  ASSERT_TRUE(file.ok()) << file.error().ToString()
                         << " (regenerate: impasto calibrate basis --out calibration/basis/default_basis.csv)";
  for (int c = 0; c < 3; ++c) {
    for (int l = 0; l < kN; ++l) {
      // 1e-12: the same SVD up to round-off across compilers/BLAS; a stale file differs by
      // far more.
      EXPECT_NEAR(file->functions[static_cast<size_t>(c)][l],
                  built->functions[static_cast<size_t>(c)][l], 1e-12);
    }
  }
  // The simulator reads it as an ordinary spectral table (layout 1, sidecar checked).
  auto table = spectral::LoadSpectralTable(DefaultBasisPath());
  ASSERT_TRUE(table.ok()) << table.error().ToString();
  EXPECT_EQ(table->size(), 3u);
}

}  // namespace
}  // namespace impasto::estimator
