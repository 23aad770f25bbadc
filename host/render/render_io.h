// Writing renders: 8- or 16-bit PNG, 16-bit TIFF, float OpenEXR (and an animated GIF for
// sequences), each tagged with its colour space where the format allows.  Here rather than in
// imaging/image_io because the display spaces need tags image_io does not carry (Display P3,
// XYZ, EXR chromaticities).  Written atomically; NaN/Inf refused before any file exists.
#pragma once

#include <filesystem>
#include <vector>

#include "common/result.h"
#include "imaging/image.h"
#include "render/colour_out.h"

namespace impasto::render {

struct WriteOptions {
  OutputSpace space = OutputSpace::kSrgb;
  int png_bits = 8;  // 8 or 16; TIFF is always 16-bit, EXR always 32-bit float
};

// `image` holds linear values in `space` (colour_out.h).  By extension: .png, .tif/.tiff,
// .exr.  Integer files get the sRGB transfer for sRGB/P3 and are linear otherwise, clamped
// to [0, 1] and rounded; EXR keeps linear floats and the primaries as `chromaticities`.
Status WriteRender(const imaging::ImageF& image, const std::filesystem::path& path,
                   const WriteOptions& options);

// Frames already quantised by the fused path (fast_render.h RenderFrameInto with
// FrameOutputFor): written as they are, same tags and atomicity as WriteRender.  .png takes
// either depth (it must match png_bits), .tif/.tiff 16-bit only; .exr is refused (it holds
// floats: use WriteRender).
Status WriteRender(const imaging::ImageU8& codes, const std::filesystem::path& path,
                   const WriteOptions& options);
Status WriteRender(const imaging::ImageU16& codes, const std::filesystem::path& path,
                   const WriteOptions& options);

// The code depth WriteRender gives `path`: 8 or 16 for integer files, 0 for EXR (floats).
// Unknown extensions are an error (ValidateRenderPath).
Result<int> FileCodeBits(const std::filesystem::path& path, const WriteOptions& options);

// The frames as one animated file (.gif: 8-bit, OpenImageIO's GIF writer, looping).
Status WriteAnimation(const std::vector<imaging::ImageF>& frames,
                      const std::filesystem::path& path, const WriteOptions& options,
                      double frames_per_second);

// The same from 8-bit frames already quantised with the space's transfer.
Status WriteAnimation(const std::vector<imaging::ImageU8>& frames,
                      const std::filesystem::path& path, const WriteOptions& options,
                      double frames_per_second);

// Checks that `path` names a format WriteRender writes (.png, .tif, .tiff, .exr), so callers
// can refuse before rendering.
Status ValidateRenderPath(const std::filesystem::path& path);

// Quantises linear values to 8 or 16 bits with the space's transfer.  Exposed for tests.
std::vector<uint16_t> Quantise(const imaging::ImageF& image, OutputSpace space, int bits);

}  // namespace impasto::render
