// Accuracy of an archive against ground truth (`impasto evaluate`, the accuracy benchmark):
// angular error of the normals, spectral RMSE against the truth reflectance and against the
// best the archive's 3-basis can do (its L2 projection), CIEDE2000 under the capture
// illuminant and under D65, A and FL11 (issue 6: a daylight, a tungsten and a narrow-band
// fluorescent viewing lamp, where metamerism shows).  Plain data in, numbers out: the callers
// read the truth files.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "archive/archive.h"
#include "common/result.h"
#include "imaging/image.h"
#include "spectral/library.h"
#include "spectral/spectrum.h"

namespace impasto::estimator {

struct NormalErrors {
  int64_t pixels = 0;     // pixels of interest (inside the mask, truth defined)
  int64_t evaluated = 0;  // of those, not flagged invalid (Q > 0)
  double flagged_fraction = 0.0;
  double mean_deg = 0.0;
  double median_deg = 0.0;
  double p95_deg = 0.0;
};

// `truth`: 3-channel unit normals, same size as the archive; pixels whose truth normal is
// zero (DiLiGenT background) or outside `mask` (when given; nonzero = inside) are skipped.
Result<NormalErrors> CompareNormals(const archive::Archive& archive, const imaging::ImageF& truth,
                                    const imaging::ImageU16* mask = nullptr);

struct SpectralErrors {
  int64_t evaluated = 0;
  double mean_rmse = 0.0;             // over 400-700 nm, reflectance units
  double mean_projection_rmse = 0.0;  // the 3-basis floor: truth vs its L2 projection
  double rmse_ratio = 0.0;            // mean_rmse / mean_projection_rmse
  double mean_de00_capture = 0.0;     // under the capture illuminant
  double mean_de00_d65 = 0.0;         // CIE D65
  double mean_de00_a = 0.0;           // CIE A
  double mean_de00_fl11 = 0.0;        // CIE FL11 (three-band fluorescent)
};

// CIEDE2000 between two reflectances seen under `illuminant` by the CIE 1931 2° observer,
// each converted to CIELAB against the perfect diffuser under that illuminant (CIE 15:2004
// §7.1, §8.2.1; Sharma, Wu, Dalal 2005).  The per-pixel figure CompareSpectra averages.
double ReflectanceDeltaE00(const spectral::Spectrum& a, const spectral::Spectrum& b,
                           const spectral::Spectrum& illuminant, const spectral::Cmfs& cmfs);

// Truth spectrum per pixel (nullptr = no truth there).  At most `max_samples` valid pixels on
// a regular grid are evaluated (ΔE00 per pixel is costly at 24 MP).
using TruthSpectrumAt = std::function<const spectral::Spectrum*(int x, int y)>;
Result<SpectralErrors> CompareSpectra(const archive::Archive& archive, const TruthSpectrumAt& truth,
                                      const spectral::Spectrum& capture_illuminant,
                                      int64_t max_samples = 200000);

}  // namespace impasto::estimator
