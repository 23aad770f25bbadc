// Exports from an archive (issue item 5): the normal map (16-bit PNG, RGB = (n + 1)/2), the
// normals as a 3-channel float EXR, a diffuse-colour preview under a chosen illuminant, and the
// reflectance spectrum S(λ) = Σ σ_k S_k(λ) (eq. 5) at a pixel or averaged over a rectangle.
#pragma once

#include <filesystem>
#include <string>

#include "archive/archive.h"
#include "common/result.h"
#include "imaging/image.h"
#include "render/colour_out.h"
#include "spectral/library.h"

namespace impasto::render {

// (n + 1)/2 per component, in [0, 1]; invalid pixels (Q = 0) are (0.5, 0.5, 1) — the flat
// normal, the usual "no relief" colour of normal maps.
imaging::ImageF NormalMapImage(const archive::Archive& archive);
// N.X, N.Y, N.Z as floats (N.Z = √(1 − x² − y²), archive.h).
imaging::ImageF NormalsImage(const archive::Archive& archive);

// Body colour without shading: the pixel's reflectance under `illuminant` seen head-on,
// XYZ = M_E σ (response.h), then to the output space.  Invalid pixels are black.
Result<imaging::ImageF> DiffusePreview(const archive::Archive& archive,
                                       const spectral::Spectrum& illuminant,
                                       const spectral::Cmfs& cmfs, const ColourOptions& colour);

struct PixelRect {
  int x = 0, y = 0, width = 1, height = 1;
};
// "X,Y" (one pixel) or "X,Y,W,H".
Result<PixelRect> ParseRect(std::string_view spec);

// Mean reflectance over the valid pixels of `rect` (error if none or outside the archive).
Result<spectral::Spectrum> ReflectanceIn(const archive::Archive& archive, const PixelRect& rect);

// CSV "wavelength_nm,reflectance" on the canonical grid, written atomically, with a comment
// header naming the archive region and the basis.
Status WriteSpectrumCsv(const spectral::Spectrum& s, const std::string& comment,
                        const std::filesystem::path& path);

}  // namespace impasto::render
