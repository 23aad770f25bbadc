// Primal active-set QP for the bounded reflectance step (see reflectance_bounded.h).
#include "estimator/reflectance_bounded.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include <Eigen/Dense>

namespace impasto::estimator {
namespace {

constexpr int kN = spectral::kNumSamples;
constexpr int kConstraints = 2 * kN;  // lo and hi at each wavelength
// Each iteration adds or drops one constraint; with 122 constraints and 3 unknowns a handful
// of iterations suffice in practice.  The cap only guards against cycling on degenerate
// vertices (adjacent wavelengths give nearly parallel constraints); the iterate stays
// feasible, so stopping early returns a physical, slightly sub-optimal σ.
constexpr int kMaxIterations = 500;
// A step shorter than this (relative to |σ|) is a zero step: the iterate minimises the
// quadratic on the current working set.  Not smaller: two nearly parallel active
// constraints (adjacent wavelengths) make the KKT system ill-conditioned, and its round-off
// then leaves steps of ~1e-12 that would otherwise be taken forever.
constexpr double kZeroStep = 1e-10;
// How far (in reflectance) an iterate may overstep a bound; far below any physical meaning.
constexpr double kFeasibilityTolerance = 1e-10;

// Constraint i reads a_iᵀσ ≥ b_i: i < 61 is Ŝ(λ_i) ≥ lo, i ≥ 61 is −Ŝ(λ_{i−61}) ≥ −hi.
Eigen::RowVector3d Row(const BasisMatrix& basis, int i) {
  return i < kN ? Eigen::RowVector3d(basis.row(i)) : Eigen::RowVector3d(-basis.row(i - kN));
}
double Bound(int i, double lo, double hi) { return i < kN ? lo : -hi; }

// The smallest slack of σ over all constraints (> 0: strictly inside the bounds).
double MinSlack(const BasisMatrix& basis, double lo, double hi, const Eigen::Vector3d& x) {
  const Eigen::Matrix<double, kN, 1> s = basis * x;
  return std::min(s.minCoeff() - lo, hi - s.maxCoeff());
}

// The primal method must not start on a degenerate vertex: at σ = 0 with lo = 0 all 61
// lower-bound planes meet, and adding and dropping them can cycle.  If `start` is not
// strictly inside, use the span's best approximation to the flat mid-range spectrum
// (strictly inside for a PCA basis, whose first component is positive), if that is.
Eigen::Vector3d StrictlyFeasibleStart(const BasisMatrix& basis, double lo, double hi,
                                      const Eigen::Vector3d& start) {
  if (MinSlack(basis, lo, hi, start) > 0.0) return start;
  const Eigen::Vector3d mid = basis.completeOrthogonalDecomposition().solve(
      Eigen::Matrix<double, kN, 1>::Constant(0.5 * (lo + hi)));
  if (mid.allFinite() && MinSlack(basis, lo, hi, mid) > 0.0) return mid;
  return start;
}

}  // namespace

BoundedQpResult SolveBoundedQp(const Eigen::Matrix3d& q, const Eigen::Vector3d& c,
                               const BasisMatrix& basis, double lo, double hi,
                               const Eigen::Vector3d& start) {
  BoundedQpResult out;
  Eigen::Vector3d x = StrictlyFeasibleStart(basis, lo, hi, start);
  std::vector<int> working;
  for (out.iterations = 0; out.iterations < kMaxIterations; ++out.iterations) {
    const Eigen::Vector3d g = q * x - c;
    const int m = static_cast<int>(working.size());
    // The equality-constrained subproblem min ½pᵀQp + gᵀp s.t. a_iᵀp = 0 (i ∈ W) through its
    // KKT system [Q Aᵀ; A 0][p; ν] = [−g; 0] (Nocedal & Wright eq. 16.5).
    Eigen::MatrixXd kkt = Eigen::MatrixXd::Zero(3 + m, 3 + m);
    Eigen::VectorXd rhs = Eigen::VectorXd::Zero(3 + m);
    kkt.topLeftCorner(3, 3) = q;
    rhs.head(3) = -g;
    for (int w = 0; w < m; ++w) {
      const Eigen::RowVector3d a = Row(basis, working[static_cast<size_t>(w)]);
      kkt.block(3 + w, 0, 1, 3) = a;
      kkt.block(0, 3 + w, 3, 1) = a.transpose();
    }
    const Eigen::VectorXd sol = kkt.fullPivLu().solve(rhs);
    if (!sol.allFinite()) break;
    const Eigen::Vector3d p = sol.head(3);
    if (p.norm() <= kZeroStep * (1.0 + x.norm())) {
      // Stationary on W: the multipliers of the original problem are μ = −ν; all μ ≥ 0 means
      // the KKT conditions hold and x is the constrained minimiser (Q is positive definite).
      // Drop the constraint with a negative multiplier of lowest index (Bland's rule; with
      // the ratio test's lowest-index tie-break it prevents cycling on degenerate vertices).
      int drop = -1;
      for (int w = 0; w < m; ++w) {
        if (-sol(3 + w) < -1e-12 &&
            (drop < 0 || working[static_cast<size_t>(w)] < working[static_cast<size_t>(drop)])) {
          drop = w;
        }
      }
      if (drop < 0) {
        out.converged = true;
        break;
      }
      working.erase(working.begin() + drop);
      continue;
    }
    // Longest step along p that keeps every constraint outside W satisfied.
    double alpha = 1.0;
    int blocking = -1;
    for (int i = 0; i < kConstraints; ++i) {
      if (std::find(working.begin(), working.end(), i) != working.end()) continue;
      const Eigen::RowVector3d a = Row(basis, i);
      const double ap = a.dot(p);
      if (ap >= -1e-300) continue;
      // Harris-style tolerance: a constraint blocks only once violated by more than
      // kFeasibilityTolerance, so a step is never of zero length merely because two nearly
      // parallel constraints (adjacent wavelengths at the spectrum's minimum) take turns.
      const double slack =
          std::min(0.0, Bound(i, lo, hi) - kFeasibilityTolerance - a.dot(x));  // ≤ 0
      const double ratio = slack / ap;
      if (ratio < alpha) {
        alpha = ratio;
        blocking = i;
      }
    }
    x += alpha * p;
    if (blocking >= 0) working.push_back(blocking);
  }
  out.sigma = x.allFinite() ? x : Eigen::Vector3d::Zero();
  return out;
}

}  // namespace impasto::estimator
