// What the output channels integrate against: three spectral curves — the CIE 1931 x̄ȳz̄ for
// display output (eq. 19), or a camera's R, G, B sensitivities R_i(λ) (eq. 1) for predicted
// captures — and how each lamp's output is normalised.
#pragma once

#include <array>
#include <string>

#include <Eigen/Core>

#include "spectral/library.h"
#include "spectral/spectrum.h"

namespace impasto::render {

enum class Normalisation {
  // XYZ: k = 1 / Σ E(λ) ȳ(λ) Δλ, so the perfect diffuser lit head-on by a lamp of intensity 1
  // has Y = 1 (CIE 15:2004 §7.1) and the lamp's chromaticity survives.
  kLuminance,
  // Camera RGB in white-board units (METHOD.md eq. 6): channel i is divided by the white
  // board's own response Σ E R_i Δλ, so a white board lit head-on reads (1, 1, 1).
  kPerChannel,
};

struct ResponseSet {
  std::string name;  // "CIE 1931 2°" or the camera's name
  std::array<spectral::Spectrum, 3> curves;
  Normalisation normalisation = Normalisation::kLuminance;
};

ResponseSet CieXyzResponse(const spectral::Cmfs& cmfs);
ResponseSet CameraResponse(const spectral::CameraSensitivities& camera);

// Σ_λ a(λ) b(λ) Δλ on the canonical grid (the paper's integrals, eqs 1, 7, 19).
double SumProduct(const spectral::Spectrum& a, const spectral::Spectrum& b);

// Per-channel scale k_i for a lamp of SPD `spd` (see Normalisation).  Zero response (a lamp
// invisible to the channel used for normalising) gives k = 0, never Inf.
Eigen::Vector3d LampNormalisation(const ResponseSet& response, const spectral::Spectrum& spd);

// The fast path's per-lamp linear operators (the model is linear in σ and in E, eq. 10):
//   diffuse_i,k = k_i Σ E(λ) S_k(λ) c_i(λ) Δλ   (3×3, basis coefficients → output)
//   specular_i  = k_i Σ E(λ) c_i(λ) Δλ          (the lamp's own colour, for the lobe)
struct LampOperators {
  Eigen::Matrix3d diffuse = Eigen::Matrix3d::Zero();
  Eigen::Vector3d specular = Eigen::Vector3d::Zero();
};
LampOperators MakeLampOperators(const ResponseSet& response, const spectral::Spectrum& spd,
                                const std::array<spectral::Spectrum, 3>& basis);

}  // namespace impasto::render
