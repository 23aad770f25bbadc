// Spectral reflectance from the flat-fielded RGB ρ′ of eq. (6): ρ′ = H σ (7), σ̂ = H⁻¹ ρ′
// (8), Ŝ(λ) = Σ σ̂_k S_k(λ) (9).
#include "estimator/reflectance.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Dense>
#include <fmt/format.h>

#include "estimator/reflectance_bounded.h"

namespace impasto::estimator {
namespace {

constexpr int kN = spectral::kNumSamples;
constexpr const char* kChannel[3] = {"R", "G", "B"};
// cond(H) reported for an exactly singular H: beyond 1/ε of double precision the number
// carries no information, and Inf must not leave the library.
constexpr double kMaxReportedCondition = 1e16;
// Weight of the ridge term inside the prior P: it only keeps P positive definite along the
// grey direction itself, so it must stay small next to the unit weight of the chroma terms.
constexpr double kPriorRidge = 1e-3;

// P = I − ĝĝᵀ + ε I in σ-space (the basis is orthonormal, so ‖Bσ‖ = ‖σ‖): the squared
// distance of Ŝ from the line of neutral spectra, ĝ being the unit coefficient vector of the
// basis's best approximation to a flat (grey) reflectance.  Homogeneous in σ, so the solve
// stays one 3×3 matrix.
Eigen::Matrix3d NeutralPrior(const Eigen::Matrix<double, kN, 3>& b) {
  const Eigen::Vector3d g =
      b.completeOrthogonalDecomposition().solve(Eigen::Matrix<double, kN, 1>::Ones());
  Eigen::Matrix3d p = Eigen::Matrix3d::Identity();
  if (g.norm() > 0.0) p -= g.normalized() * g.normalized().transpose();
  return p + kPriorRidge * Eigen::Matrix3d::Identity();
}

}  // namespace

Result<ReflectanceModel> ReflectanceModel::Create(const spectral::CameraSensitivities& camera,
                                                  const spectral::Spectrum& illuminant,
                                                  const Basis& basis,
                                                  const ReflectanceOptions& options) {
  if (!illuminant.AllFinite() || illuminant.Min() < 0.0 || !(illuminant.Max() > 0.0)) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "illuminant SPD must be finite, non-negative and not all zero",
                     "illuminant");
  }
  for (int i = 0; i < 3; ++i) {
    if (!camera.rgb[static_cast<size_t>(i)].AllFinite()) {
      return MakeError(ErrorCode::kInvalidArgument, "sensitivity holds NaN or Inf",
                       fmt::format("camera '{}' channel {}", camera.name, kChannel[i]));
    }
  }
  for (int j = 0; j < 3; ++j) {
    if (!basis.functions[static_cast<size_t>(j)].AllFinite()) {
      return MakeError(ErrorCode::kInvalidArgument, "basis function holds NaN or Inf",
                       fmt::format("basis S_{}", j));
    }
  }
  if (!(options.max_condition >= 1.0) || !(options.max_reflectance > 0.0) ||
      !(options.bound_tolerance >= 0.0) || !std::isfinite(options.max_reflectance)) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "need max_condition ≥ 1, finite max_reflectance > 0, bound_tolerance ≥ 0",
                     "ReflectanceOptions");
  }

  ReflectanceModel m;
  m.basis_ = basis;
  m.max_reflectance_ = options.max_reflectance;
  m.bound_tolerance_ = options.bound_tolerance;
  for (int l = 0; l < kN; ++l) {
    for (int j = 0; j < 3; ++j) m.basis_matrix_(l, j) = basis.functions[static_cast<size_t>(j)][l];
  }
  // h_ij = ∫E S_j R_i dλ / ∫E R_i dλ: eq. (7) divided row by row by the white board's output
  // (S = 1), which is what eq. (6)'s division by the white frame does to ρ.
  for (int i = 0; i < 3; ++i) {
    const spectral::Spectrum& r = camera.rgb[static_cast<size_t>(i)];
    const double white = spectral::Integrate(illuminant, r);
    if (!(white > 0.0)) {
      return MakeError(ErrorCode::kInvalidArgument,
                       "channel sees no light under this illuminant (∫E R dλ = 0): its ρ′ "
                       "would be undefined",
                       fmt::format("camera '{}' channel {}", camera.name, kChannel[i]));
    }
    for (int j = 0; j < 3; ++j) {
      m.h_(i, j) = spectral::Integrate(illuminant, basis.functions[static_cast<size_t>(j)], r) /
                   white;
    }
  }

  Eigen::JacobiSVD<Eigen::Matrix3d> svd(m.h_);
  const Eigen::Vector3d sv = svd.singularValues();
  m.condition_ = sv(2) > sv(0) / kMaxReportedCondition ? sv(0) / sv(2) : kMaxReportedCondition;
  if (!(sv(0) > 0.0)) {
    return MakeError(ErrorCode::kNumerical, "H of eq. (7) is zero: the camera sees none of "
                     "the basis under this illuminant", "H");
  }

  if (m.condition_ <= options.max_condition) {
    // The paper's eq. (8).
    m.solve_ = m.h_.inverse();
    m.normal_matrix_ = m.h_.transpose() * m.h_;
  } else {
    // Near-singular H (a narrow-line lamp, overlapping channels): ρ′ fixes only some
    // directions of σ.  Generalised Tikhonov, σ̂ = (HᵀH + λP)⁻¹Hᵀρ′, with P the distance of
    // Ŝ from the neutral (grey) spectra rather than the plain ridge P = I: a ridge pulls the
    // undetermined directions toward σ = 0, i.e. toward black, darkening every colour, while
    // with no information about chroma the least-committal physical answer is "as neutral as
    // the measurement allows" (a single 550 nm line giving ρ′ = 0.5 yields the 50 % grey,
    // not a dark spike; a roughness prior was tried and left a ±25 % ripple, because the
    // basis's smoothest member is not flat).  λ = σ_max(H)²/max_condition: directions of H
    // with σ_i² ≫ λ keep what was measured; weaker ones are filled from the prior.
    m.regularised_ = true;
    m.regularisation_lambda_ = sv(0) * sv(0) / options.max_condition;
    m.normal_matrix_ = m.h_.transpose() * m.h_ +
                       m.regularisation_lambda_ * NeutralPrior(m.basis_matrix_);
    m.solve_ = m.normal_matrix_.ldlt().solve(m.h_.transpose());
  }
  if (!m.solve_.allFinite()) {
    return MakeError(ErrorCode::kNumerical,
                     fmt::format("the solve matrix is not finite (cond(H) = {:.3g})",
                                 m.condition_),
                     "H");
  }

  // A strictly feasible start for the bounded step: the flat half-white spectrum's best
  // approximation in the span, scaled into the interior, when it is strictly inside the
  // bounds (true for PCA bases, whose first component is positive); else σ = 0 (on the lower
  // bound, still feasible).
  const Eigen::Matrix<double, kN, 1> half =
      Eigen::Matrix<double, kN, 1>::Constant(0.5 * options.max_reflectance);
  const Eigen::Vector3d grey = m.basis_matrix_.completeOrthogonalDecomposition().solve(half);
  const Eigen::Matrix<double, kN, 1> s_grey = m.basis_matrix_ * grey;
  if (grey.allFinite() && s_grey.minCoeff() > 0.0 && s_grey.maxCoeff() < options.max_reflectance) {
    m.interior_point_ = grey;
  }
  return m;
}

Eigen::Vector3d ReflectanceModel::Solve(const Eigen::Vector3d& rho_prime) const {
  // A sample that is not a number carries no colour; the estimator flags such pixels invalid.
  if (!rho_prime.allFinite()) return Eigen::Vector3d::Zero();
  const Eigen::Vector3d sigma = solve_ * rho_prime;
  const Eigen::Matrix<double, kN, 1> s = basis_matrix_ * sigma;
  if (sigma.allFinite() && s.minCoeff() >= -bound_tolerance_ &&
      s.maxCoeff() <= max_reflectance_ + bound_tolerance_) {
    return sigma;
  }
  // Ŝ leaves the bounds: minimise the same quadratic as the plain solve, ‖Hσ − ρ′‖² (+ λσᵀPσ),
  // over the σ whose spectrum stays within bounds at all 61 wavelengths.
  const Eigen::Vector3d c = h_.transpose() * rho_prime;
  return SolveBoundedQp(normal_matrix_, c, basis_matrix_, -bound_tolerance_,
                        max_reflectance_ + bound_tolerance_, interior_point_)
      .sigma;
}

}  // namespace impasto::estimator
