// Camera outputs from spectra: the paper's camera model and its basis matrix.
#pragma once

#include <array>

#include <Eigen/Core>

#include "spectral/library.h"
#include "spectral/spectrum.h"

namespace impasto::spectral {

// METHOD.md eq. 1: ρ_i = Σ_λ E(λ) S(λ) R_i(λ) Δλ, i = R, G, B, over the canonical grid.
Eigen::Vector3d CameraResponse(const Spectrum& reflectance, const Spectrum& illuminant,
                               const CameraSensitivities& camera);

// METHOD.md eq. 7: h_ij = Σ_λ E(λ) S_j(λ) R_i(λ) Δλ, so that ρ = H σ for a reflectance
// S = Σ_j σ_j S_j (eq. 5).  Row i = channel, column j = basis function.
Eigen::Matrix3d ResponseMatrix(const std::array<Spectrum, 3>& basis, const Spectrum& illuminant,
                               const CameraSensitivities& camera);

}  // namespace impasto::spectral
