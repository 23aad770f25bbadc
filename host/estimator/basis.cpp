// The reflectance basis of eq. (5), built as in the paper's §4.1: principal components of a
// set of measured reflectances WITHOUT mean removal, so the first component is the (positive,
// smooth) mean-like shape of the paper's Fig. 11 and the 3 components span the dominant
// subspace of the uncentred data, which is what a 3-coefficient model can reproduce.
#include "estimator/basis.h"

#include <cmath>
#include <string>

#include <Eigen/Dense>
#include <fmt/format.h>

#include "spectral/library.h"

namespace impasto::estimator {
namespace {

constexpr int kN = spectral::kNumSamples;

// The relative singular value below which a component is treated as absent: a set of rank
// < k cannot give k orthonormal directions that mean anything (double precision leaves
// ~1e-15·σ_max of round-off in the SVD, so 1e-12 separates real structure from noise).
constexpr double kRankTolerance = 1e-12;

}  // namespace

Result<Basis> BuildPcaBasis(const std::vector<const spectral::SpectralTable*>& sets, int k) {
  if (k < 1 || k > 3) {
    return MakeError(ErrorCode::kInvalidArgument,
                     fmt::format("k = {} components requested; the archive holds 1 to 3", k),
                     "--k");
  }
  if (sets.empty()) {
    return MakeError(ErrorCode::kInvalidArgument, "no reflectance set given for the basis");
  }
  size_t rows = 0;
  for (const spectral::SpectralTable* set : sets) {
    if (set == nullptr) return MakeError(ErrorCode::kInvalidArgument, "null reflectance set");
    rows += set->size();
  }
  if (rows < static_cast<size_t>(k)) {
    return MakeError(ErrorCode::kInvalidArgument,
                     fmt::format("{} spectra cannot give {} principal components", rows, k));
  }

  // The uncentred data matrix X (spectra × 61), one row per measured reflectance.
  Eigen::MatrixXd x(static_cast<Eigen::Index>(rows), kN);
  Eigen::Index r = 0;
  std::string source = "PCA without mean removal (SVD of the uncentred spectra x 61 matrix) of ";
  for (size_t s = 0; s < sets.size(); ++s) {
    const spectral::SpectralTable& set = *sets[s];
    for (size_t i = 0; i < set.size(); ++i, ++r) {
      const spectral::Spectrum& spectrum = set.at(i);
      if (!spectrum.AllFinite()) {
        const std::string name = i < set.names().size() ? set.names()[i] : std::to_string(i);
        return MakeError(ErrorCode::kOutOfRange, "spectrum holds NaN or Inf",
                         fmt::format("{}: {}", set.name(), name));
      }
      for (int l = 0; l < kN; ++l) x(r, l) = spectrum[l];
    }
    source += fmt::format("{}{} ({} spectra)", s == 0 ? "" : " + ", set.name(), set.size());
  }
  source += fmt::format("; {} components", k);

  // X = U Σ Vᵀ: the right singular vectors are the eigenvectors of the uncentred scatter
  // XᵀX, ordered by σ², i.e. by the share of Σ‖S‖² each captures.
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(x, Eigen::ComputeThinV);
  const Eigen::VectorXd& sv = svd.singularValues();
  const double total = sv.squaredNorm();
  if (!(total > 0.0)) {
    return MakeError(ErrorCode::kNumerical, "every spectrum in the set is zero", source);
  }
  Basis basis;
  basis.source = source;
  for (int c = 0; c < k; ++c) {
    if (sv(c) <= kRankTolerance * sv(0)) {
      return MakeError(ErrorCode::kNumerical,
                       fmt::format("the set has rank {} < {}: component {} is undetermined", c,
                                   k, c),
                       source);
    }
    Eigen::VectorXd v = svd.matrixV().col(c);
    // The SVD fixes each direction only up to sign; the paper's Fig. 11 draws the first
    // component positive, so choose the sign with a positive sum over λ.
    if (v.sum() < 0.0) v = -v;
    spectral::Spectrum f;
    for (int l = 0; l < kN; ++l) f[l] = v(l);
    basis.functions[static_cast<size_t>(c)] = f;
    basis.variance_fraction[static_cast<size_t>(c)] = sv(c) * sv(c) / total;
  }
  return basis;
}

Result<Basis> DefaultBasis() {
  IMPASTO_ASSIGN_OR_RETURN(spectral::SpectralTable rawtoaces,
                           spectral::LoadReflectanceSet("rawtoaces190"));
  IMPASTO_ASSIGN_OR_RETURN(spectral::SpectralTable cie2017,
                           spectral::LoadReflectanceSet("cie2017"));
  return BuildPcaBasis({&rawtoaces, &cie2017}, 3);
}

std::array<double, 3> ProjectOntoBasis(const Basis& basis, const spectral::Spectrum& s) {
  // Least squares min ‖Bσ − s‖² through the normal equations.  A basis from BuildPcaBasis is
  // orthonormal (BᵀB = I, σ = Bᵀs), but one read from a file or built by hand need not be;
  // the complete orthogonal decomposition also gives the minimum-norm answer when a component
  // is zero (k < 3), leaving that coefficient 0.
  Eigen::Matrix<double, kN, 3> b;
  Eigen::Matrix<double, kN, 1> y;
  for (int l = 0; l < kN; ++l) {
    for (int c = 0; c < 3; ++c) b(l, c) = basis.functions[static_cast<size_t>(c)][l];
    y(l) = std::isfinite(s[l]) ? s[l] : 0.0;
  }
  const Eigen::Vector3d sigma = b.completeOrthogonalDecomposition().solve(y);
  std::array<double, 3> out{};
  for (int c = 0; c < 3; ++c) {
    out[static_cast<size_t>(c)] = std::isfinite(sigma(c)) ? sigma(c) : 0.0;
  }
  return out;
}

spectral::Spectrum Reconstruct(const Basis& basis, const std::array<double, 3>& sigma) {
  spectral::Spectrum out;  // zero
  for (size_t c = 0; c < 3; ++c) out += basis.functions[c] * sigma[c];
  return out;
}

}  // namespace impasto::estimator
