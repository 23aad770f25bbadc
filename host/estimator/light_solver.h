// Least squares for photometric stereo, eq. (4): n̂ ∝ (LᵀL)⁻¹Lᵀ I′ over the kept lights.
//
// The hot loop never inverts a matrix.  With N ≤ kMaxCachedLights lights there are only 2^N
// kept subsets (512 for the booth's 9 lamps), so each subset's pseudo-inverse rows, the
// diagonal of its hat matrix (for leave-one-out residuals) and √cond(LᵀL) are computed once
// and looked up by the kept bitmask.  Larger light sets (DiLiGenT's 96) are solved per call.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

namespace impasto::estimator {

inline constexpr int kMaxLights = 128;       // per-pixel scratch arrays are sized by this
inline constexpr int kMaxCachedLights = 12;  // 2^12 subsets × ~50 floats ≈ 800 KB

// What the solver knows about one kept subset.  Entries of dropped lights are zero.
struct SubsetSolve {
  // Row-major 3 × N: b = Σ_j pinv[j] · I′_j, with pinv[j] = (LᵀL)⁻¹ l_j (eq. 4).
  std::vector<float> pinv;
  // h_jj = l_jᵀ(LᵀL)⁻¹l_j: leave-one-out residual = r_j / (1 − h_jj) (Cook & Weisberg 1982).
  std::vector<float> hat;
  float sqrt_cond = 0.0f;  // √(λ_max/λ_min) of LᵀL, i.e. the 2-norm condition of L
  int count = 0;
  bool solvable = false;   // ≥ 3 lights and LᵀL numerically of rank 3
};

// Fills `out` for the lights whose bits are set in `kept` (lights ≥ 64 never cached; for the
// direct path `kept_flags` gives the set instead).
void ComputeSubsetSolve(const std::vector<Eigen::Vector3f>& directions, const uint8_t* kept_flags,
                        SubsetSolve& out);

// Subset solves for one fixed set of light directions.  Cached when N ≤ kMaxCachedLights:
// either all 2^N eagerly (shared read-only across threads) or lazily (one per thread and
// geometry tile, for near lights whose directions change across the canvas).
class SubsetSolver {
 public:
  enum class Fill { kEager, kLazy };
  SubsetSolver() = default;
  SubsetSolver(std::vector<Eigen::Vector3f> directions, Fill fill);

  // New directions for the lazy mode (next geometry tile); invalidates every cached entry
  // without freeing memory.
  void Reset(const std::vector<Eigen::Vector3f>& directions);

  int light_count() const { return static_cast<int>(directions_.size()); }
  bool cached() const { return cached_; }
  const std::vector<Eigen::Vector3f>& directions() const { return directions_; }

  // The solve for the kept set (kept_flags[j] != 0 ⇔ bit j of mask).  Const for the eager
  // cache; the lazy cache and the direct path write into this object (one per thread).
  const SubsetSolve& Get(uint32_t mask, const uint8_t* kept_flags);
  const SubsetSolve& GetEager(uint32_t mask) const { return entries_[mask]; }

 private:
  std::vector<Eigen::Vector3f> directions_;
  bool cached_ = false;
  bool lazy_ = false;
  std::vector<SubsetSolve> entries_;
  std::vector<uint32_t> generation_;  // lazy: entry valid when == current_generation_
  uint32_t current_generation_ = 1;
  SubsetSolve scratch_;               // uncached path
};

}  // namespace impasto::estimator
