// Spectral reflectance from camera RGB: ρ = H σ (7), σ̂ = H⁻¹ ρ (8), Ŝ = Σ σ̂_k S_k (9),
// with h_ij = ∫ E(λ) S_j(λ) R_i(λ) dλ.
#pragma once

#include <Eigen/Core>

#include "common/result.h"
#include "estimator/basis.h"
#include "spectral/library.h"
#include "spectral/spectrum.h"

namespace impasto::estimator {

struct ReflectanceOptions {
  // H is near-singular when E is a narrow line or the channels overlap; above this condition
  // number the solve is Tikhonov-regularised instead of a plain inverse.
  double max_condition = 1e4;
  // Physical bounds on Ŝ(λ) (white-board units: a perfect white is 1): Ŝ is kept within
  // [−bound_tolerance, max_reflectance + bound_tolerance].  The tolerance is the basis's own
  // overshoot: the L2 projections of the 313 real reflectances of rawtoaces190, cie2017 and
  // the ColorChecker onto the default basis span [−0.111, 1.116], so a tighter bound would
  // exclude the best the 3-basis can represent (measured, ColorChecker via Canon 5D Mark II
  // under A: mean ΔE00 1.21 unbounded, 1.27 at 0.15, 1.60 at 0).  0.15 still stops the wild
  // solutions of a near-singular H.
  double max_reflectance = 1.0;
  double bound_tolerance = 0.15;
};

class ReflectanceModel {
 public:
  static Result<ReflectanceModel> Create(const spectral::CameraSensitivities& camera,
                                         const spectral::Spectrum& illuminant,
                                         const Basis& basis,
                                         const ReflectanceOptions& options = {});

  // h_ij of eq. (7), normalised so that a perfect white (S = 1) under E gives ρ_W = (1,1,1)
  // — the white-board division of eq. (6) puts ρ′ in exactly those units.
  const Eigen::Matrix3d& H() const { return h_; }
  // The matrix the hot loop applies: σ̂ = M ρ′ (plain H⁻¹ or its regularised form).
  const Eigen::Matrix3d& SolveMatrix() const { return solve_; }
  double condition_number() const { return condition_; }
  bool regularised() const { return regularised_; }
  // The bounds Solve() keeps Ŝ(λ) within: [−bound_tolerance(), max_reflectance() +
  // bound_tolerance()] (a caller's fast pre-check should use the same numbers).
  double bound_tolerance() const { return bound_tolerance_; }
  double max_reflectance() const { return max_reflectance_; }

  // σ̂ for one pixel, then bounded so that 0 ≤ Ŝ(λ) ≤ max_reflectance where that is
  // achievable (a small constrained least-squares step when the plain solve leaves bounds).
  Eigen::Vector3d Solve(const Eigen::Vector3d& rho_prime) const;
  // ρ_D of eq. (14): the predicted diffuse output at normal incidence, = H σ.
  Eigen::Vector3d DiffuseRgb(const Eigen::Vector3d& sigma) const { return h_ * sigma; }
  // The camera's response to the lamp itself in the same units (= (1,1,1) by the
  // normalisation above): the colour of the specular term, eq. (10).
  Eigen::Vector3d IlluminantRgb() const { return Eigen::Vector3d::Ones(); }

  const Basis& basis() const { return basis_; }

 private:
  Basis basis_;
  Eigen::Matrix3d h_ = Eigen::Matrix3d::Zero();
  Eigen::Matrix3d solve_ = Eigen::Matrix3d::Zero();
  double condition_ = 0.0;
  bool regularised_ = false;
  double max_reflectance_ = 1.0;
  Eigen::Matrix<double, spectral::kNumSamples, 3> basis_matrix_;
  // Added by reflectance.cpp: the quadratic the bounded step minimises, ½σᵀQσ − (Hᵀρ′)ᵀσ
  // with Q = HᵀH (+ λP when regularised), so its unconstrained minimiser is SolveMatrix()ρ′.
  Eigen::Matrix3d normal_matrix_ = Eigen::Matrix3d::Identity();
  double regularisation_lambda_ = 0.0;
  double bound_tolerance_ = 0.15;
  Eigen::Vector3d interior_point_ = Eigen::Vector3d::Zero();  // strictly feasible start

 public:
  double regularisation_lambda() const { return regularisation_lambda_; }
};

}  // namespace impasto::estimator
