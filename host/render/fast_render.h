// Rendering straight into the frame a file or a display holds: the colour transform
// (colour_out.h OutputMatrix) folded into each lamp's operators, the sRGB transfer
// (IEC 61966-2-1) and the 8/16-bit quantisation fused into the same pass, so a frame is
// written once and never re-read (RenderInto followed by ApplyMatrix and Quantise reads and
// writes the 100 MB float frame of a 4K render three times).  Rows are computed by the
// orthographic vector kernel (fast_ortho.h) where it applies, else by the general per-pixel
// path; TBB runs bands of rows.
#pragma once

#include <Eigen/Core>

#include "common/result.h"
#include "imaging/image.h"
#include "render/render.h"

namespace impasto::render {

enum class RowKernel {
  kAuto,      // the orthographic vector kernel where it applies, else per pixel
  kPerPixel,  // the general per-pixel path everywhere (reference for tests and the bench)
};

struct FrameOutput {
  // Applied to the response's output (XYZ or camera RGB) before the frame's encoding.
  Eigen::Matrix3d matrix = Eigen::Matrix3d::Identity();
  // Integer frames only: encode with the sRGB transfer (fast_encode.h, ≤ 1e-6 from the
  // IEC 61966-2-1 formula) before quantising; linear codes otherwise.
  bool srgb_transfer = false;
  RowKernel kernel = RowKernel::kAuto;
};

// Linear floats in the output space.  With the default FrameOutput this is RenderInto.
Status RenderFrameInto(const Canvas& canvas, const Material& material, const Lighting& lighting,
                       const Camera& camera, const ResponseSet& response,
                       const RenderOptions& options, const FrameOutput& output,
                       imaging::ImageF* frame);
// Codes ⌊max · E(clamp(v, 0, 1)) + 0.5⌋, the rounding of render_io.h Quantise; an error (and
// unspecified content) when any pixel's value is NaN/Inf.  Frames of the right shape are
// reused.
Status RenderFrameInto(const Canvas& canvas, const Material& material, const Lighting& lighting,
                       const Camera& camera, const ResponseSet& response,
                       const RenderOptions& options, const FrameOutput& output,
                       imaging::ImageU8* frame);
Status RenderFrameInto(const Canvas& canvas, const Material& material, const Lighting& lighting,
                       const Camera& camera, const ResponseSet& response,
                       const RenderOptions& options, const FrameOutput& output,
                       imaging::ImageU16* frame);

}  // namespace impasto::render
