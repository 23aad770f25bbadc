// The reflectance basis S_k(λ) of the 3-D linear model, eq. (5): the leading principal
// components of a set of measured reflectances, WITHOUT mean removal (§4.1; the paper's
// Fig. 11 shows the first component positive and smooth).
#pragma once

#include <array>
#include <string>
#include <vector>

#include "common/result.h"
#include "spectral/spectrum.h"
#include "spectral/table.h"

namespace impasto::estimator {

struct Basis {
  std::array<spectral::Spectrum, 3> functions;  // orthonormal in Σ_λ (no Δλ), S_0 ≥ 0
  std::array<double, 3> variance_fraction{};     // share of Σ‖S‖² each component captures
  std::string source;                            // which sets, how many spectra
};

// PCA without mean removal (i.e. SVD of the uncentred data matrix) over the union of the
// sets; the sign of each component fixed so that its sum over λ is positive.  k ≤ 3 here
// (the archive stores 3 coefficients).
Result<Basis> BuildPcaBasis(const std::vector<const spectral::SpectralTable*>& sets, int k = 3);

// The booth's default basis: PCA over calibration/data's rawtoaces190 + cie2017 sets.
Result<Basis> DefaultBasis();

// Least-squares coefficients of a spectrum on the basis (the best the 3-basis can do: the
// L2 projection the accuracy targets are measured against).
std::array<double, 3> ProjectOntoBasis(const Basis& basis, const spectral::Spectrum& s);
spectral::Spectrum Reconstruct(const Basis& basis, const std::array<double, 3>& sigma);

}  // namespace impasto::estimator
