// From the renderer's XYZ to what a display or a file holds (METHOD.md §6, eq. 19 and after):
// colorimetric output (no adaptation, as in the paper) or adapted to the display white by
// Bradford or CAT16; sRGB, Display P3, linear Rec. 709 or XYZ; exposure in EV.
#pragma once

#include <string>
#include <string_view>

#include <Eigen/Core>

#include "common/result.h"
#include "imaging/image.h"

namespace impasto::render {

enum class OutputSpace { kSrgb, kDisplayP3, kLinearRec709, kXyz };
enum class Adaptation { kNone, kBradford, kCat16 };

Result<OutputSpace> ParseOutputSpace(std::string_view name);  // srgb | p3 | linear | xyz
Result<Adaptation> ParseAdaptation(std::string_view name);    // none | bradford | cat16
const char* OutputSpaceName(OutputSpace space);
// Whether integer files of this space carry the sRGB transfer (sRGB and Display P3 do).
bool UsesSrgbTransfer(OutputSpace space);

struct ColourOptions {
  OutputSpace space = OutputSpace::kSrgb;
  Adaptation adaptation = Adaptation::kNone;
  double exposure_ev = 0.0;  // output scaled by 2^EV
};

// linear output = 2^EV · M_space · A(scene_white → D65) · XYZ, with A = I for kNone.  The
// display white of all four spaces is D65 (IEC 61966-2-1, SMPTE EG 432-1); XYZ output is
// adapted to D65 too when adaptation is asked for.  Errors: a scene white that cannot be
// adapted from (no light) or a non-finite exposure.
Result<Eigen::Matrix3d> OutputMatrix(const ColourOptions& options,
                                     const Eigen::Vector3d& scene_white_xyz);

// Applies a 3×3 to every pixel of a 3-channel image, in place.
void ApplyMatrix(const Eigen::Matrix3d& m, imaging::ImageF* image);

}  // namespace impasto::render
