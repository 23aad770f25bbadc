// Spectral sampling grids.  The canonical grid is the paper's: 400-700 nm at 5 nm, 61 samples
// (METHOD.md §Rendering: "61 samples, so line spectra of fluorescent lamps survive").
#pragma once

namespace impasto::spectral {

struct SpectralGrid {
  double start_nm = 400.0;
  double step_nm = 5.0;
  int count = 61;

  double end_nm() const { return start_nm + step_nm * (count - 1); }
  double WavelengthNm(int i) const { return start_nm + step_nm * i; }
  bool operator==(const SpectralGrid&) const = default;
};

inline constexpr int kNumSamples = 61;
inline constexpr double kStartNm = 400.0;
inline constexpr double kStepNm = 5.0;
inline constexpr double kEndNm = 700.0;
inline constexpr SpectralGrid kCanonicalGrid{kStartNm, kStepNm, kNumSamples};

}  // namespace impasto::spectral
