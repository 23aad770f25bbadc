// The archive: what the estimator learned about a painting, per pixel and global, in one
// OpenEXR file (issue 3 §5; format documented in docs/archive-format.md).
//
// Per pixel, the paper's 5 reals (§6 "Storage"): the unit normal's x, y in the camera frame
// (N.Z = sqrt(1 − x² − y²) ≥ 0) and 3 basis coefficients σ_k (eq. 5), plus a confidence Q
// (0 = invalid).  Channels: N.X, N.Y, S.0, S.1, S.2, Q, 32-bit float.
#pragma once

#include <array>
#include <filesystem>
#include <string>

#include "common/result.h"
#include "imaging/image.h"
#include "spectral/spectrum.h"

namespace impasto::archive {

// Bumped on any incompatible change; readers refuse newer versions with a clear error.
inline constexpr int kFormatVersion = 1;

// The Torrance–Sparrow varnish lobe, METHOD.md eqs (10)–(13); constant over the painting.
struct SpecularLobe {
  bool present = false;          // false: "no specular lobe" (too few reliable highlights)
  double gamma_rad = 0.0;        // roughness γ of D(φ,γ) = exp(−ln2 φ²/γ²), eq. (11)
  double beta = 0.0;             // specular strength β, eq. (10)
  double refractive_index = 1.45;  // n of the Fresnel term, eq. (12), fixed as in the paper
  std::string reason;            // why it is absent, or how it was fitted
};

struct Archive {
  int format_version = kFormatVersion;
  // Planar, one channel each, all the same size.
  imaging::ImageF normal_x, normal_y;
  std::array<imaging::ImageF, 3> coefficients;  // σ_0..σ_2 of the basis below
  imaging::ImageF confidence;                   // 0 = invalid, 1 = fully trusted

  // The reflectance basis S_k(λ) on the canonical grid (eq. 5): S(λ) = Σ σ_k S_k(λ).
  std::array<spectral::Spectrum, 3> basis;
  std::string basis_source;       // e.g. "PCA of rawtoaces190 + cie2017, no mean removal"

  std::string camera;             // camera sensitivities used (name)
  std::string capture_illuminant; // name of the lamp SPD E(λ) used for H
  spectral::Spectrum capture_illuminant_spd;
  SpecularLobe specular;

  double canvas_width_mm = 0.0;   // physical size (0 = unknown: renderers assume 1 px = 1 mm)
  double canvas_height_mm = 0.0;
  std::string calibration_version;  // which calibration bundle produced it ("" = none)
  std::string estimator_json;       // what the estimator chose and why (JSON text)

  int width() const { return normal_x.width(); }
  int height() const { return normal_x.height(); }
};

// Writes atomically (temporary file, then rename).  Refuses NaN/Inf in any channel.
Status WriteArchive(const Archive& archive, const std::filesystem::path& path);

// Reads and validates: channel set, sizes, header attributes, format version (a newer
// version is an error naming it), finite values, |(N.X, N.Y)| ≤ 1.
Result<Archive> ReadArchive(const std::filesystem::path& path);

}  // namespace impasto::archive
