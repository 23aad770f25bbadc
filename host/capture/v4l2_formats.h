// The V4L2 pixel formats the booth reads, the order it asks for them in, and the conversion
// of one mapped buffer to 16-bit RGB (pixel_convert.h).  Internal to host/capture.
//
// Order: with CaptureSettings::prefer_raw, raw Bayer first (deepest first: 16, 12, 10, 8 bits,
// since more bits are more photometric resolution), then RGB24, BGR24, YUYV; without it the
// processed formats first and raw only when nothing else is offered.  Packed raw ("P"
// variants), compressed (MJPEG) and planar formats are not read: a device that offers only
// those is refused at Open() listing what it offers.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "capture/pixel_convert.h"
#include "common/result.h"
#include "imaging/image.h"

namespace impasto::capture::v4l2 {

enum class FormatKind { kRgb24, kBgr24, kYuyv, kBayer };

struct PixelFormat {
  uint32_t fourcc = 0;
  const char* name = "";  // as FrameMeta::pixel_format reports it
  FormatKind kind = FormatKind::kRgb24;
  BayerOrder bayer = BayerOrder::kRggb;  // kBayer only
  int bits = 8;                          // bits per sample
  int bytes_per_pixel = 3;
};

// The format with this fourcc, or nullptr when the booth does not read it.
const PixelFormat* FindPixelFormat(uint32_t fourcc);

// Every readable format, in the order Open() asks for them.
std::vector<const PixelFormat*> PreferenceOrder(bool prefer_raw);

// "RGB3", "YUYV", "pRAA": the four characters of a fourcc (non-printing as '?').
std::string FourccName(uint32_t fourcc);

// One frame to 16-bit RGB.  Errors name `device`.
Result<imaging::ImageU16> ConvertFrame(const PixelFormat& format, std::span<const uint8_t> bytes,
                                       int width, int height, size_t stride_bytes,
                                       const std::string& device);

}  // namespace impasto::capture::v4l2
