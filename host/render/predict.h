// Held-out-light prediction (issue item 6): an archive rendered under one of a stack's own
// lamps, in the camera's linear RGB in white-board units (response.h, the estimator's H of
// eq. 7), then put back into the stack's code values and file encoding so that it can be
// compared with the captured frame file for file.
//
// The inverse of the estimator's flat-field (estimator/flatfield.cpp, METHOD.md eqs 3, 6):
//   with white frames:  code = D + ρ′ · (W − D) / (ρ_W · cos θ_W)
//   without (RTI, DiLiGenT): code = black + ρ′ · rgb_intensity · (white_level − black_level)
// where ρ′ is the render without the lamp's 1/r² (the board or the falloff carries it).
#pragma once

#include <filesystem>
#include <vector>

#include "archive/archive.h"
#include "common/result.h"
#include "imaging/image.h"
#include "imaging/stack.h"

namespace impasto::render {

// Linear code values (as Stack frames hold them) predicted for frame `index` of `stack`.
// The camera and lamp SPD are the archive's own (what σ was estimated with); the view is
// the stack's camera: orthographic, or a pinhole at camera_distance_mm on the axis.
Result<imaging::ImageU16> PredictFrame(const archive::Archive& archive,
                                       const imaging::Stack& stack, size_t index);

// Writes a predicted frame under the captured frame's own file name in `dir`, in the stack's
// encoding and format: linear 16-bit PNG/TIFF, or sRGB 8-bit JPEG (quality 95) for kSrgb.
Status WritePredictedFrame(const imaging::ImageU16& frame, const imaging::Stack& stack,
                           size_t index, const std::filesystem::path& dir);

// The 8-bit sRGB codes an sRGB stack would hold for linear 16-bit codes (v / 65535 encoded).
std::vector<uint8_t> EncodeSrgb8(const imaging::ImageU16& linear);

}  // namespace impasto::render
