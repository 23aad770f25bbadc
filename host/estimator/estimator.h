// The estimator: from a capture stack to an archive (normals, reflectance coefficients,
// varnish lobe, confidence), in-process, for the CLI and the daemon alike.
// The method is METHOD.md (Tominaga & Tanaka); each stage cites its equation in its file.
#pragma once

#include <string>
#include <vector>

#include "archive/archive.h"
#include "common/result.h"
#include "imaging/image.h"
#include "imaging/stack.h"

namespace impasto::estimator {

// How highlight/shadow samples are rejected before photometric stereo (§3.2 and beyond).
enum class Selection {
  kNone,       // plain least squares over every light (the baseline)
  kPaperRule,  // ρ̄_j > w1·ρ̄ highlight, ρ̄_j < w2·ρ̄ shadow (the paper, §3.2)
  kRobust,     // the project's default: see selection docs (residual-based, min count,
               // condition bound with re-admission); measured against kPaperRule
};

struct EstimatorOptions {
  Selection selection = Selection::kRobust;
  double w1 = 1.2;  // paper §3.2
  double w2 = 0.1;  // paper §3.2
  bool use_luminance = false;  // false: G channel as in the paper; true: mean of R, G, B
  bool fit_specular = true;    // eqs (14)–(18); declines with a reason when data is too thin
  bool refine_normals_with_specular = false;  // improvement: explain highlights, not drop them
  std::string basis_set;       // reflectance set for the PCA basis ("" = the default)
  std::string basis_csv;       // a basis file (basis_io.h), e.g. a calibration bundle's;
                               // wins over basis_set ("" = none)
  std::string camera;          // override the stack's camera ("" = stack's, else default)
  int threads = 0;             // 0 = all cores

  // Added with the implementation (docs/estimator.md measures each against the paper's rule).
  bool residual_rejection = true;  // kRobust: drop the worst leave-one-out Lambertian outlier
  bool enforce_min_kept = true;    // min kept count + √cond bound, re-admitting least outlying
  bool robust_use_w1 = false;      // kRobust: also apply the paper's w1 highlight rule first
  int min_kept = 4;                // lights kept at least (when that many are usable)
  double max_sqrt_cond = 6.0;      // √cond(LᵀL) bound of the kept lights
  int max_rejections = 3;          // residual rejections per pixel at most
  double outlier_fraction = 0.15;  // reject a darker-than-predicted sample (LOO residual)
                                   // beyond this × albedo
  double highlight_fraction = 0.3; // reject a brighter-than-predicted sample beyond this × albedo
  double specular_cone_deg = 50.0; // kRobust: drop a brighter-than-predicted sample whose half
                                   // vector is within this of the normal (0 = off)
  int specular_cone_drops = 3;      // at most this many such drops per pixel
  double saturation_fraction = 0.98;  // raw ≥ this × white_level is clipped
  // An estimate with more than this fraction of its pixels invalid is an error, not an
  // archive (1.0: write whatever comes out; the CLI's --allow-invalid).
  double max_invalid_fraction = 0.5;
  double noise_floor_codes = -1.0;    // (I − dark) below this is shadow; < 0: 5√2 σ_read of dark
  int specular_max_pixels = 4'000'000;  // the lobe fit samples a grid of at most this many
  // Near lamps: directions are held constant over square geometry tiles whose direction error
  // stays within this bound (FlatFieldSetup::Create; measured in docs/estimator.md "Near lamps:
  // the tile bound").  Ignored for distant lamps.
  double tile_direction_error_deg = 0.2;
  bool scalar_pass = false;  // benchmarks/tests only: every pixel through the scalar path, no
                             // vectorised fast path or selection (fast_pass.h; same results)
};

// Per-pixel quality planes beside the archive (issue 3 §3).
struct Quality {
  imaging::Image<uint8_t> kept_count;  // lights kept after selection
  imaging::ImageF sqrt_cond;           // √cond(LᵀL) of the kept lights
  imaging::Image<uint8_t> flags;       // bit 0 saturated sample seen, bit 1 shadow, bit 2 invalid
};

struct EstimateResult {
  archive::Archive archive;
  Quality quality;
  std::string report_json;  // what was modelled and why, stage timings, counts
  // Every default taken because the stack did not say (camera, lamp spectrum, distant lamps
  // for lack of a pixel pitch), one sentence each; also the report's "assumptions".
  std::vector<std::string> assumptions;
};

// Before any work: the lamp directions must span the three dimensions of a normal.  Refuses
// (kInvalidArgument, naming the lamp directions) fewer than 3 lamps, or directions whose
// matrix L (one unit row per lamp) has cond(L) = σ_max/σ_min above kMaxLightSetCond, with the
// condition number in the message.  Near lamps are judged by their nominal directions.
inline constexpr double kMaxLightSetCond = 100.0;
Status CheckLightGeometry(const imaging::Stack& stack);
// cond(L) of the stack's nominal lamp directions; +inf when they are rank-deficient.
double LightSetCondition(const imaging::Stack& stack);

Result<EstimateResult> Estimate(const imaging::Stack& stack, const EstimatorOptions& options);

}  // namespace impasto::estimator
