// Conversions from the packed pixel formats cameras deliver to the 16-bit interleaved RGB
// the rest of the booth reads.  Pure functions on byte spans, so they are tested without a
// device; the V4L2 and libcamera backends call them on their mapped buffers.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>

#include "common/result.h"
#include "imaging/image.h"

namespace impasto::capture {

// YUYV 4:2:2 (V4L2_PIX_FMT_YUYV: bytes Y0 Cb Y1 Cr per pixel pair), limited-range BT.601
// (ITU-R BT.601-7: Y' in 16..235, Cb/Cr in 16..240) to R'G'B' scaled to 0..65535 and
// clamped.  `stride_bytes` ≥ 2·width; width must be even.
Result<imaging::ImageU16> YuyvToRgb16(std::span<const uint8_t> data, int width, int height,
                                      size_t stride_bytes);

// Packed 8-bit RGB, 3 bytes per pixel.  `bgr` = bytes in B,G,R order (libcamera RGB888,
// V4L2_PIX_FMT_BGR24); otherwise R,G,B (V4L2_PIX_FMT_RGB24, libcamera BGR888).  Each code
// is scaled by 65535/255 = 257 exactly, so 255 -> 65535.
Result<imaging::ImageU16> Rgb24ToRgb16(std::span<const uint8_t> data, int width, int height,
                                       size_t stride_bytes, bool bgr);

}  // namespace impasto::capture
