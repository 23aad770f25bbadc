// Per-pixel data selection (§3.2 and the project's robust rule), the least-squares normal of
// eq. (4), the diffuse reflectance of eqs (6)-(8) and the highlight sample of eq. (16).
// Plain functions on fixed-size scratch: no heap allocation per pixel.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "estimator/light_solver.h"
#include "estimator/photometric.h"

namespace impasto::estimator {

// Thresholds of SolvePixel/SolveReflectance, shared with the fast path (fast_pass.cpp), which
// must apply exactly the same tests.
// A light whose leave-one-out leverage 1 − h_jj is below this is the only one pinning a
// direction of LᵀL: its residual says nothing (it is fitted exactly).
inline constexpr float kMinOneMinusHat = 1e-3f;
// Planes stay finite: rank-deficient subsets report this instead of ∞.
inline constexpr float kMaxReportedSqrtCond = 1e6f;
// Model-based highlight rejection needs a leave-one-out excess of at least 0.5 % of the
// albedo (above 16-bit quantisation) before it drops a sample.  Measured on DiLiGenT: 2 %
// loses most of the gain (ball median 2.21° instead of 1.87°), 0.5 % keeps it.
inline constexpr float kConeMinFraction = 0.005f;
// A normal this far below the image plane is not a fit of a visible surface.
inline constexpr float kMinNormalZ = -0.2f;
// The reflectance pre-check stays this far inside the model's bounds (see SolveReflectance).
inline constexpr float kBoundCheckMargin = 1e-4f;

// The samples of one pixel after dark subtraction and flat-field (eqs 3, 6), white units.
struct PixelSamples {
  float f[kMaxLights][3];       // I′_jc
  float mean[kMaxLights];       // ρ̄_j: mean of the RGB outputs (§3.2)
  float g[kMaxLights];          // the photometric-stereo intensity: G channel or luminance
  bool saturated[kMaxLights];   // clipped raw sample
  bool unusable[kMaxLights];    // the white board cannot normalise it
  bool below_floor[kMaxLights]; // (I − D) within the noise: a shadow by absolute threshold
};

struct PixelResult {
  float n[3] = {0.0f, 0.0f, 1.0f};  // unit normal, N.Z ≥ 0; (0, 0, 1) when invalid
  float albedo = 0.0f;              // |b| of eq. (4) in white units
  float rho[3] = {0.0f, 0.0f, 0.0f};    // ρ′ at normal incidence (eq. 6)
  float sigma[3] = {0.0f, 0.0f, 0.0f};  // basis coefficients (eq. 8)
  float q = 0.0f;                   // confidence in [0, 1], 0 = invalid
  float sqrt_cond = 0.0f;
  float rms_relative = 0.0f;        // RMS Lambertian residual of the kept lights / albedo
  int kept = 0;
  uint8_t flags = 0;
  bool valid = false;
  bool bounded = false;             // σ came from the bounded solve
  uint8_t kept_flags[kMaxLights];
};

// Multipliers applied to (I − D) [÷ (W − D)] per light and channel, for one geometry tile
// (the whole canvas for distant lamps).
struct TileConstants {
  std::vector<Eigen::Vector3f> directions;
  float k[kMaxLights][3];
};
// Directions and flat-field constants for a tile centred at continuous pixel (cx, cy).
void FillTile(const FlatFieldSetup& setup, double cx, double cy, TileConstants& tile);
// Eqs (3), (6) for every sample of pixel (x, y).
void LoadSamples(const FlatFieldSetup& setup, const SelectionParams& params,
                 const TileConstants& tile, int x, int y, PixelSamples& samples);
bool InMask(const FlatFieldSetup& setup, int x, int y);

// Selection and the normal; fills n, albedo, kept, flags, sqrt_cond, q, valid.
void SolvePixel(const SelectionParams& params, const std::vector<Eigen::Vector3f>& directions,
                int lights, SubsetSolver& solver, const PixelSamples& ps, PixelResult& r);

// ρ′ from the kept lights and σ = Mρ′ (bounded when Ŝ leaves [0, 1]).  A pixel whose every
// kept light is grazing (cos θ < min_cos_reflectance, eq. 6) becomes invalid.
void SolveReflectance(const SelectionParams& params, const std::vector<Eigen::Vector3f>& directions,
                      int lights, const ReflectanceStep& refl, const PixelSamples& ps,
                      PixelResult& r);

// Eq. (16): j* = argmax_j of ρ′_j over all lights, ρ_S = ρ′_{j*} − ρ_D, with the direction
// of j* at this pixel.  False when any candidate light is clipped (the highlight is censored)
// or the mean of ρ_S is below −floor; faint positive samples are kept for the fit's median.
bool ExtractHighlight(const std::vector<Eigen::Vector3f>& directions, int lights,
                      const ReflectanceStep& refl, const PixelSamples& ps, const PixelResult& r,
                      float floor, SpecularCandidate& out);

// The confidence of a valid pixel from its kept count, √cond and relative residual (see
// docs/estimator.md "Quality"): never 0 for a valid pixel, 1 for a well-posed clean fit.
float Confidence(int kept, float sqrt_cond, float rms_relative);

}  // namespace impasto::estimator
