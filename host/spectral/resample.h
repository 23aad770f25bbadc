// Resampling between spectral grids (the implementation behind ResampleToCanonical).
//
// Policy (also in calibration/README.md):
//  * a target wavelength that coincides with a source sample (within 1e-6 nm) takes that
//    sample unchanged: 1 nm and 5 nm tables are point-sampled, which is how CIE 15:2004 §7.1
//    abridges its 1 nm CMF and illuminant tables to 5 nm (averaging would blur them and move
//    the white point);
//  * between samples of a uniform grid with at least 6 samples: Sprague (1880) quintic
//    interpolation with the CIE 167:2005 boundary extension, the method CIE 167 recommends for
//    uniformly spaced spectral data;
//  * between samples of a non-uniform grid (or one with fewer than 6 samples): linear
//    interpolation, which cannot overshoot where spacing is irregular;
//  * outside the source range: an error by default; OutOfRange::kHoldEnds repeats the end
//    value for gaps of at most max_hold_nm.  Nothing is ever clamped silently.
#pragma once

#include <span>
#include <string_view>
#include <vector>

#include "common/result.h"
#include "spectral/grid.h"
#include "spectral/spectrum.h"

namespace impasto::spectral {

// The wavelengths of a grid, start + i * step.
std::vector<double> GridWavelengthsNm(const SpectralGrid& grid);

// Resamples (wavelengths_nm, values) at `target_nm` with the policy above.  Errors name
// `where`: fewer than 2 samples, mismatched lengths, NaN/Inf, wavelengths not strictly
// increasing, a target outside the covered range.
Result<std::vector<double>> Resample(std::span<const double> wavelengths_nm,
                                     std::span<const double> values,
                                     std::span<const double> target_nm, std::string_view where,
                                     const ResampleOptions& options = {});

// The reverse of ResampleToCanonical, for exporting and round trips: the canonical spectrum
// at any grid inside 400-700 nm (Sprague between the 5 nm samples).
Result<std::vector<double>> ResampleFromCanonical(const Spectrum& spectrum,
                                                  std::span<const double> target_nm,
                                                  const ResampleOptions& options = {});

}  // namespace impasto::spectral
