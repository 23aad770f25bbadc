// The bounded least-squares step of the reflectance solve: keep Ŝ(λ) = Σ σ_k S_k(λ) physical
// (lo ≤ Ŝ(λ) ≤ hi at each of the 61 wavelengths) while staying as close as possible to the
// measurement in the metric of the unconstrained solve.
#pragma once

#include <Eigen/Core>

#include "spectral/grid.h"

namespace impasto::estimator {

using BasisMatrix = Eigen::Matrix<double, spectral::kNumSamples, 3>;

struct BoundedQpResult {
  Eigen::Vector3d sigma = Eigen::Vector3d::Zero();
  int iterations = 0;
  bool converged = false;  // KKT conditions met; otherwise the last feasible iterate
};

// Minimises ½σᵀQσ − cᵀσ subject to lo ≤ (Bσ)_λ ≤ hi for every λ, by the primal active-set
// method (Nocedal & Wright, Numerical Optimization, 2nd ed., Algorithm 16.3) started from a
// feasible `start` (replaced by the basis's mid-range grey when `start` lies on a bound and
// that grey is strictly inside: starting on a degenerate vertex can make the method cycle).  Q must be symmetric positive definite.  At most 3 constraints
// are active at once (3 unknowns), so each step solves a KKT system of size ≤ 6.  The result
// is always feasible (to round-off) and finite.
BoundedQpResult SolveBoundedQp(const Eigen::Matrix3d& q, const Eigen::Vector3d& c,
                               const BasisMatrix& basis, double lo, double hi,
                               const Eigen::Vector3d& start);

}  // namespace impasto::estimator
