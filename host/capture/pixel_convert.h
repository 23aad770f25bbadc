// Conversions from the packed pixel formats cameras deliver to the 16-bit interleaved RGB
// the rest of the booth reads.  Pure functions on byte spans, so they are tested without a
// device; the V4L2 and libcamera backends call them on their mapped buffers.  Raw Bayer
// mosaics are demosaiced with OpenCV (cv::demosaicing, bilinear), which only this file sees.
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

// Colour filter layout of a raw Bayer mosaic, named by its top-left 2x2 tile read row by
// row (V4L2_PIX_FMT_SRGGB8 = kRggb: R G on row 0, G B on row 1).
enum class BayerOrder { kRggb, kGrbg, kGbrg, kBggr };

// A raw Bayer frame to 16-bit RGB.  `bits` is 8 (one byte per sample) or 10, 12 or 16 (one
// little-endian 16-bit word per sample, value in the low `bits` bits: V4L2_PIX_FMT_SRGGB10
// and friends, not the packed "P" variants).  Samples are first widened to 16 bits by bit
// replication (WidenTo16), so full scale maps to 65535 and 0 to 0, then demosaiced
// bilinearly; the one-pixel border is OpenCV's replicated estimate.  Width and height must
// be even (whole 2x2 tiles) and at least 2; a 10/12-bit sample above its full scale is
// kOutOfRange naming the pixel (a wrong format).
Result<imaging::ImageU16> BayerToRgb16(std::span<const uint8_t> data, int width, int height,
                                       size_t stride_bytes, BayerOrder order, int bits);

// Widens a `bits`-bit code (1..16) to 16 bits by bit replication: 0 -> 0, full scale -> 65535,
// within 1 code of v·65535/(2^bits − 1).
uint16_t WidenTo16(uint32_t code, int bits);

}  // namespace impasto::capture
