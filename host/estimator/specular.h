// Fitting the varnish lobe, eqs (14)–(18) of METHOD.md: extract specular samples, transform
// them by the Fresnel and geometry terms, and fit (γ, β) by Levenberg–Marquardt (Ceres), n
// fixed.  γ and β are constant over the painting.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "archive/archive.h"
#include "common/result.h"
#include "imaging/image.h"

namespace impasto::estimator {

// One candidate highlight at pixel (x, y): the light j* with the largest normalised output
// and ρ_S = ρ′_{j*} − ρ_D (eq. 16), both in white-board units (eq. 15).
struct SpecularCandidate {
  int x = 0;
  int y = 0;
  int light = 0;            // index into `light_directions`
  Eigen::Vector3d rho_s;    // eq. (16), per channel
  // The direction toward lamp `light` at this pixel (unit, camera frame), for near lamps
  // whose direction varies over the canvas; zero = use light_directions[light].  With the
  // booth's lamps 1 m away, the canvas-centre direction is off by up to ~7° at the corners of
  // a 200 × 160 mm painting, which shifts φ by ~half that: as much as the lobe's γ (0.07 rad).
  Eigen::Vector3f light_direction = Eigen::Vector3f::Zero();
};

struct SpecularFitInput {
  const imaging::ImageF* normals = nullptr;  // 3 channels, unit, camera frame (estimated)
  std::vector<Eigen::Vector3d> light_directions;  // unit, toward each lamp (camera frame)
  Eigen::Vector3d view_direction{0.0, 0.0, 1.0};
  std::vector<SpecularCandidate> candidates;
  double refractive_index = 1.45;  // n, fixed (§5.2)
};

struct SpecularFitOptions {
  double max_tilt_deg = 50.0;         // §5.2: drop pixels whose normal tilts more than 50°
  // 2-D smoothing of the normal field (OpenCV) before φ (§5.2).  Off by default: the paper
  // smoothed noisy normals, but the highlights sit on stroke ridges and walls a pixel or two
  // wide, and a blur of σ = 1.5 px turns their normals by more than the lobe's width: on the
  // simulated 1000×800 painting (realistic noise) it took β from 37.6 to 23.8 (truth 40), and
  // together with centre-of-canvas lamp directions and the candidate floor, γ 0.295, β 6.8.
  double smoothing_sigma_px = 0.0;
  int phi_bins = 64;                  // resampling to even density along φ
  int min_samples = 50;               // fewer reliable samples: decline, "no specular lobe"
  double min_rho_s = 0.02;            // samples below this (white units) are not trusted
  double initial_gamma_rad = 0.1;
  // Added (reflect): start from the data (log-linear fit of the binned samples, else peak and
  // half-max width), falling back to initial_gamma_rad; false starts at initial_gamma_rad.
  bool data_driven_start = true;
  double initial_beta = 0.0;  // > 0 overrides the data-driven β start
};

struct SpecularFitResult {
  archive::SpecularLobe lobe;   // present = false with a reason when declined
  int samples_used = 0;
  double rms_residual = 0.0;
  std::vector<double> phi_rad, rho_s;  // the resampled points that were fitted (for reports)
};

// Never fails on thin data: declines with a stated reason instead.  Errors only for inputs
// that are malformed (null normals, light index out of range).
Result<SpecularFitResult> FitSpecularLobe(const SpecularFitInput& input,
                                          const SpecularFitOptions& options = {});

}  // namespace impasto::estimator
