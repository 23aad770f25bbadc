// Subset solves for eq. (4); see light_solver.h.
#include "estimator/light_solver.h"

#include <cassert>
#include <cmath>

#include <Eigen/Dense>

namespace impasto::estimator {

namespace {

// LᵀL below this relative eigenvalue is treated as rank-deficient: the kept lights are
// coplanar (with the origin) to within float precision of the frames, and no normal is
// determined along the missing direction.
constexpr double kRankTolerance = 1e-6;

}  // namespace

void ComputeSubsetSolve(const std::vector<Eigen::Vector3f>& directions, const uint8_t* kept_flags,
                        SubsetSolve& out) {
  const int n = static_cast<int>(directions.size());
  out.pinv.assign(static_cast<size_t>(3 * n), 0.0f);
  out.hat.assign(static_cast<size_t>(n), 0.0f);
  out.count = 0;
  out.solvable = false;
  out.sqrt_cond = 0.0f;
  Eigen::Matrix3d ltl = Eigen::Matrix3d::Zero();
  for (int j = 0; j < n; ++j) {
    if (!kept_flags[j]) continue;
    const Eigen::Vector3d l = directions[static_cast<size_t>(j)].cast<double>();
    ltl += l * l.transpose();
    ++out.count;
  }
  if (out.count < 3) return;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(ltl);
  const double lambda_min = eig.eigenvalues()(0);
  const double lambda_max = eig.eigenvalues()(2);
  if (!(lambda_max > 0.0) || lambda_min <= kRankTolerance * lambda_max) {
    // Coplanar or nearly so: report the (huge) condition but do not solve.
    out.sqrt_cond = lambda_min > 0.0 ? static_cast<float>(std::sqrt(lambda_max / lambda_min))
                                     : std::numeric_limits<float>::max();
    return;
  }
  out.sqrt_cond = static_cast<float>(std::sqrt(lambda_max / lambda_min));
  // Inverse through the eigen-decomposition: stable for the conditions we accept.
  const Eigen::Matrix3d inv = eig.eigenvectors() *
                              eig.eigenvalues().cwiseInverse().asDiagonal() *
                              eig.eigenvectors().transpose();
  for (int j = 0; j < n; ++j) {
    if (!kept_flags[j]) continue;
    const Eigen::Vector3d l = directions[static_cast<size_t>(j)].cast<double>();
    const Eigen::Vector3d p = inv * l;
    for (int r = 0; r < 3; ++r) out.pinv[static_cast<size_t>(r * n + j)] = static_cast<float>(p(r));
    out.hat[static_cast<size_t>(j)] = static_cast<float>(l.dot(p));
  }
  out.solvable = true;
}

SubsetSolver::SubsetSolver(std::vector<Eigen::Vector3f> directions, Fill fill)
    : directions_(std::move(directions)) {
  const int n = light_count();
  cached_ = n <= kMaxCachedLights;
  lazy_ = fill == Fill::kLazy;
  if (!cached_) return;
  const uint32_t subsets = 1u << n;
  entries_.resize(subsets);
  generation_.assign(subsets, 0);
  if (!lazy_) {
    uint8_t flags[kMaxCachedLights];
    for (uint32_t mask = 0; mask < subsets; ++mask) {
      for (int j = 0; j < n; ++j) flags[j] = (mask >> j) & 1u;
      ComputeSubsetSolve(directions_, flags, entries_[mask]);
      generation_[mask] = current_generation_;
    }
  }
}

void SubsetSolver::Reset(const std::vector<Eigen::Vector3f>& directions) {
  assert(directions.size() == directions_.size());
  directions_ = directions;
  ++current_generation_;
  if (current_generation_ == 0) {  // wrapped: clear explicitly once every 2^32 tiles
    std::fill(generation_.begin(), generation_.end(), 0u);
    current_generation_ = 1;
  }
}

const SubsetSolve& SubsetSolver::Get(uint32_t mask, const uint8_t* kept_flags) {
  if (!cached_) {
    ComputeSubsetSolve(directions_, kept_flags, scratch_);
    return scratch_;
  }
  if (lazy_ && generation_[mask] != current_generation_) {
    ComputeSubsetSolve(directions_, kept_flags, entries_[mask]);
    generation_[mask] = current_generation_;
  }
  return entries_[mask];
}

}  // namespace impasto::estimator
