// The clean-pixel fast path of the photometric pass (photometric.cpp).
//
// Most pixels of a painting keep every light: no sample is clipped, in the noise floor or
// below w2·ρ̄ (§3.2), and the all-lights least-squares fit of eq. (4) passes every rejection
// test of the robust rule (half-vector cone, leave-one-out residual).  For those pixels the
// scalar SolvePixel only confirms its first fit.  This path evaluates exactly those tests on
// blocks of pixels held as structure-of-arrays floats, so the compiler vectorises each loop
// across pixels (AVX-512 / AVX2 / SSE2 chosen at run time, see fast_pass.cpp), and finishes
// the pixels that pass (normal, albedo, ρ′ and σ of eqs 6-8, confidence, quality planes).
// The pixels that only fail a selection test of the first fit go on to RunSelectionBlock
// (fast_select.cpp), which runs SolvePixel's drop steps with a kept mask per pixel; every other
// pixel is marked for the unchanged scalar path.  Same arithmetic in the same order as
// SolvePixel/SolveReflectance, so the results are the scalar path's bits (the tests FastPass.*
// compare every plane exactly).  Measured in docs/estimator.md "Measured: speed".
#pragma once

#include <cstdint>
#include <vector>

#include "estimator/light_solver.h"
#include "estimator/photometric.h"
#include "estimator/selection.h"

namespace impasto::estimator {

// Pixels per block: ~45 KB of block arrays (L2).  A multiple of 16 (AVX-512 lanes), which
// RunSelectionBlock's padding relies on.  64 → 128 measured 176 → 170 ms per MP (fewer scalar
// remainder iterations); 256 gave 169.
inline constexpr int kFastBlock = 128;
static_assert(kFastBlock % 16 == 0);
inline constexpr int kFastMaxLights = kMaxCachedLights;

// The constants of one geometry tile (the whole canvas for distant lamps): the all-lights
// solve of eq. (4), the per-light terms of the rejection tests, the flat-field constants and
// the reflectance step, resolved once so the kernel reads nothing else.
struct FastPathTile {
  bool enabled = false;
  int lights = 0;
  // Eq. (4) for the full kept set: b = Σ_j pinv[·][j] I′_j; 1 − h_jj for leave-one-out.
  float pinv[3][kFastMaxLights] = {};
  float lx[kFastMaxLights] = {}, ly[kFastMaxLights] = {}, lz[kFastMaxLights] = {};
  float one_minus_hat[kFastMaxLights] = {};
  uint8_t loo_ok[kFastMaxLights] = {};   // 1 − h_jj ≥ kMinOneMinusHat
  // Half vectors q_j = l_j + v (v = +z) and |q_j|, as SolvePixel forms them.
  float qx[kFastMaxLights] = {}, qy[kFastMaxLights] = {}, qz[kFastMaxLights] = {};
  float qn[kFastMaxLights] = {};
  uint8_t cone_ok[kFastMaxLights] = {};  // loo_ok and |q_j| > 1e-6
  float k[kFastMaxLights][3] = {};       // flat-field multipliers (TileConstants::k)
  float reported_sqrt_cond = 0.0f;       // min(√cond, kMaxReportedSqrtCond)
  float conf_count_cond = 0.0f;          // c_count · c_cond of Confidence() for all lights
  // Selection (SelectionParams, resolved).
  bool cone = false;
  bool residual = false;
  bool luminance = false;
  float cone_cos = 1.0f;
  float w2 = 0.0f;
  float highlight_fraction = 1.0f;
  float outlier_fraction = 1.0f;
  float min_cos = 0.05f;
  // Flat-field (FlatFieldSetup).
  bool white = false;
  float black = 0.0f;
  float saturation = 65535.0f;
  float floor_codes = 0.0f;
  // Reflectance (ReflectanceStep): σ = M ρ′ and its bound envelope.
  float solve[3][3] = {};
  float row_max[3] = {}, row_min[3] = {};
  float bound_lo = 0.0f, bound_hi = 0.0f;  // Solve's bounds, kBoundCheckMargin inside
  const Eigen::Vector3f* check_rows = nullptr;  // per-wavelength rows when the envelope fails
  int check_count = 0;
  bool has_bounded_solve = false;  // out of bounds → the scalar path runs the bounded solve
};

// Fills `tile` for the current directions of `solver`; tile.enabled is false when the fast
// path does not apply (not the robust rule, the w1 rule on, ≠ 3 channels, more lights than
// cached, or the all-lights set itself fails the √cond bound) — the pass is then all scalar.
void PrepareFastPathTile(const FlatFieldSetup& setup, const SelectionParams& params,
                         const ReflectanceStep& refl, const TileConstants& constants,
                         SubsetSolver& solver, FastPathTile& tile);

// The results of one block, structure-of-arrays.  `clean[i]` = 1: pixel x0 + i is finished
// here (all lights kept, flags 0); 0: it goes to the scalar path.  The flat-fielded samples
// stay for eq. (16) (ExtractHighlight) of the clean pixels, and for SolvePixel of the pixels
// with `samples_ok` that failed a selection test (no second LoadSamples).
struct alignas(64) FastBlock {
  float f[kFastMaxLights][3][kFastBlock];
  float mean[kFastMaxLights][kFastBlock];
  float g[kFastMaxLights][kFastBlock];
  float b[3][kFastBlock];  // the all-lights fit of eq. (4) and its albedo |b|
  float albedo[kFastBlock];
  float n[3][kFastBlock];
  float rho[3][kFastBlock];
  float sigma[3][kFastBlock];
  float q[kFastBlock];
  int32_t clean[kFastBlock];
  int32_t samples_ok[kFastBlock];  // every sample usable: f, mean, g equal LoadSamples'
  int32_t w2_shadow[kFastBlock];   // a light below w2·ρ̄ (§3.2)
  // Filled by RunSelectionBlock for the pixels it finishes (selected[i] = 1).
  int32_t selected[kFastBlock];
  int32_t kept[kFastBlock];
  int32_t flags[kFastBlock];
  float sqrt_cond[kFastBlock];
};

// Every kept subset's solve of the eager cache (distant lamps) as flat arrays, so that a block
// can look up each pixel's own subset (vector gathers) while it drops lights.
struct FastSelectionTable {
  bool enabled = false;
  int lights = 0;
  std::vector<float> pinv;           // [mask][3][lights], as SubsetSolve::pinv
  std::vector<float> one_minus_hat;  // [mask][lights]: 1 − h_jj
  std::vector<float> sqrt_cond;      // [mask]: min(√cond, kMaxReportedSqrtCond)
  std::vector<int32_t> accept;       // [mask]: solvable and (no bound or √cond ≤ the bound)
  int floor_count = 3;               // SolvePixel's floor on the kept count
  int cone_drops = 0;                // 0: the cone step is off
  int max_rejections = 0;            // 0: the residual step is off
  // Near lamps (BuildTileSelectionTable): a subset is copied from the tile's lazy solver on
  // first use, since a tile's pixels touch a few dozen of the 2^N subsets (filling all 512
  // per 24 px tile cost more than the vectorised selection saved: measured 753 → 1013 ms).
  SubsetSolver* lazy = nullptr;      // null: every subset is filled (the eager cache)
  std::vector<uint8_t> filled;       // [mask], lazy only
  bool enforce_cond = false;         // accept's √cond bound (SelectionParams)
  float max_sqrt_cond = 0.0f;
};
void BuildFastSelectionTable(const FlatFieldSetup& setup, const SelectionParams& params,
                             const SubsetSolver& eager, FastSelectionTable& table);
// Near lamps: the same table for one geometry tile, filled lazily from the tile's `solver`
// (so SolvePixel of the tile's scalar pixels reads the very same solves); the table keeps its
// memory from tile to tile.  Not enabled when the tile's fast path is off.
void BuildTileSelectionTable(const FlatFieldSetup& setup, const SelectionParams& params,
                             const FastPathTile& tile, SubsetSolver& solver, FastSelectionTable& table);

// SolvePixel's cone and residual steps, vectorised with per-pixel kept masks, for the pixels
// of the block that RunFastBlock did not finish but whose samples are all usable and that
// have no w2 shadow (all lights start kept, as in the fast path).  Sets `selected`.
// `table` is written only when it is lazy (one per thread); the eager one is shared read-only.
void RunSelectionBlock(const FastPathTile& tile, FastSelectionTable& table, int count, FastBlock& block);

// Pixels x0 .. x0 + count − 1 (count ≤ kFastBlock) of row y, eqs (3), (4), (6)-(8).
void RunFastBlock(const FlatFieldSetup& setup, const FastPathTile& tile, int x0, int count, int y,
                  FastBlock& out);

}  // namespace impasto::estimator
