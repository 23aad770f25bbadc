// The per-pixel photometric core of the estimator: dark subtraction and flat-field by the
// white board (eqs 3, 6), data selection (§3.2 and the project's robust rule), normals by
// least squares (eq. 4), the diffuse reflectance average (eq. 6) and σ = Mρ′ (eq. 8), and the
// per-pixel quality.  One pass over the uint16 frames, read in place, rows in parallel.
#pragma once

#include <array>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "common/result.h"
#include "estimator/estimator.h"
#include "estimator/light_solver.h"
#include "estimator/specular.h"
#include "imaging/stack.h"

namespace impasto::estimator {

// Flag bits of Quality::flags (bits 0-2 are estimator.h's; bit 3 is added here).
inline constexpr uint8_t kFlagSaturated = 1u << 0;  // a saturated sample was seen
inline constexpr uint8_t kFlagShadow = 1u << 1;     // a shadow sample (noise floor, w2, n·l<0)
inline constexpr uint8_t kFlagInvalid = 1u << 2;    // no trustworthy normal: Q = 0
inline constexpr uint8_t kFlagHighlight = 1u << 3;  // a bright outlier (highlight) was dropped

// Everything about the stack the pass needs, resolved once (FlatFieldSetup::Create).
struct FlatFieldSetup {
  int width = 0;
  int height = 0;
  int channels = 3;  // 1 or 3
  int lights = 0;
  std::vector<const uint16_t*> frames;  // interleaved, `channels` per pixel
  std::vector<const uint16_t*> whites;  // empty when the stack has no white board
  const uint16_t* dark = nullptr;       // null: use black_level
  int dark_channels = 0;
  const uint16_t* mask = nullptr;       // nonzero = pixel of interest (1 channel sampled)
  int mask_channels = 0;
  float black_level = 0.0f;
  float saturation_code = 65535.0f;     // raw code at or above which a sample is clipped
  float noise_floor_codes = 0.0f;       // (I − dark) below this is in the noise: shadow
  float white_reflectance = 1.0f;
  std::vector<std::array<float, 3>> inv_intensity;  // 1 / Lamp::rgb_intensity (no white)
  // Directions toward each lamp at the canvas centre; per tile when `near_lights`.
  std::vector<Eigen::Vector3f> centre_directions;
  bool near_lights = false;
  std::vector<Eigen::Vector3d> positions_mm;  // near lights only
  double pixel_pitch_mm = 0.0;
  int tile_px = 32;                       // geometry tile (near lights) and row band size
  double tile_direction_error_deg = 0.0;  // bound on the direction error of the tiling
  // Estimated from the dark frame (0 when there is none).
  double read_noise_codes = 0.0;
  double dark_mean_above_black_codes = 0.0;
  std::string describe;  // human-readable summary for the report

  static Result<FlatFieldSetup> Create(const imaging::Stack& stack,
                                       const EstimatorOptions& options);
  // Lamp directions (unit, toward the lamps) seen from canvas pixel (x, y).
  void DirectionsAt(double x_px, double y_px, std::vector<Eigen::Vector3f>& out) const;
};

// The knobs of selection and quality (EstimatorOptions resolved, float for the hot loop).
struct SelectionParams {
  Selection selection = Selection::kRobust;
  float w1 = 1.2f;
  float w2 = 0.1f;
  bool use_luminance = false;
  bool residual_rejection = true;  // kRobust: leave-one-out residual rejection
  bool enforce_min_kept = true;    // min kept count + √cond bound with re-admission
  bool apply_w1 = false;           // the paper's highlight rule ρ̄_j > w1·ρ̄ (§3.2)
  bool paper_average = false;      // eq. (6) as the paper: mean of I′/cos θ (else LS in cos θ)
  int min_kept = 4;
  float max_sqrt_cond = 6.0f;
  int max_rejections = 3;
  float outlier_fraction = 0.1f;   // reject a darker-than-predicted sample beyond this × albedo
  float highlight_fraction = 0.1f; // reject a brighter-than-predicted sample beyond this × albedo
  float specular_cone_cos = 1.0f;  // cos of the half-vector cone of model-based rejection (1 = off)
  int specular_cone_drops = 1;      // model-based rejections per pixel at most
  float min_cos_reflectance = 0.05f;  // eq. (6) divides by cos θ: skip grazing samples
  bool fast_path = true;  // clean pixels through fast_pass.h (false: EstimatorOptions::scalar_pass)
};
SelectionParams ResolveSelection(const EstimatorOptions& options);

// Where the pass writes (all planes width × height unless noted).
struct PassOutputs {
  archive::Archive* archive = nullptr;  // normal_x, normal_y, coefficients, confidence
  Quality* quality = nullptr;
  imaging::ImageF* rho_prime = nullptr;  // optional 3-channel ρ′ (tests, refinement)
  // Specular inputs on a decimated grid (stride `specular_stride`).
  imaging::ImageF* specular_normals = nullptr;  // 3 channels
  int specular_stride = 1;
  std::vector<SpecularCandidate>* candidates = nullptr;
  float candidate_floor = 0.01f;  // mean ρ_S below −floor is not a highlight candidate
};

// The reflectance step the pass applies: σ̂ = M ρ′ (eq. 8); when Ŝ(λ) = check_rows·σ leaves
// [check_lo, check_hi] (the model's own bounds, ReflectanceModel::bound_tolerance), `bounded`
// (ReflectanceModel::Solve) gives the physically bounded σ.  The check must use the same
// bounds and wavelengths as Solve: a tighter pre-check only sends pixels through Solve for it
// to return the unconstrained σ again (the old [−0.02, 1.02] pre-check on 13 wavelengths did
// that for half the bench's pixels at ~3.5 µs each).
struct ReflectanceStep {
  Eigen::Matrix3f solve = Eigen::Matrix3f::Identity();
  Eigen::Matrix3f h = Eigen::Matrix3f::Identity();  // ρ_D = H σ (eq. 14)
  std::vector<Eigen::Vector3f> check_rows;          // basis values at every sampled wavelength
  float check_lo = -std::numeric_limits<float>::infinity();
  float check_hi = std::numeric_limits<float>::infinity();
  // Per basis function k, the max and min of check_rows[·](k): Ŝ(λ) ≤ Σ_k max(σ_k·max_k,
  // σ_k·min_k) bounds every row at once, so most pixels skip the per-row check.  Infinite
  // (the default) disables the shortcut.
  Eigen::Vector3f check_row_max = Eigen::Vector3f::Constant(std::numeric_limits<float>::infinity());
  Eigen::Vector3f check_row_min = Eigen::Vector3f::Constant(-std::numeric_limits<float>::infinity());
  const void* model = nullptr;                      // ReflectanceModel*, or null (no bounds)
  Eigen::Vector3d (*bounded)(const void* model, const Eigen::Vector3d& rho) = nullptr;
};

struct PassCounts {
  int64_t pixels = 0;      // pixels of interest (inside the mask)
  int64_t invalid = 0;
  int64_t saturated = 0;   // pixels with a saturated sample
  int64_t shadowed = 0;
  int64_t highlight = 0;
  int64_t bounded_reflectance = 0;  // pixels whose σ needed the bounded solve
  int64_t fast_path = 0;   // pixels finished by the clean-pixel fast path (fast_pass.h)
  int64_t fast_selection = 0;  // pixels whose lights the vectorised selection dropped (fast_select.cpp)
  double kept_sum = 0.0;
};

Result<PassCounts> RunPhotometricPass(const FlatFieldSetup& setup, const SelectionParams& params,
                                      const ReflectanceStep& reflectance, int threads,
                                      PassOutputs& out);

}  // namespace impasto::estimator
