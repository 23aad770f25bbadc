#include "capture/pixel_convert.h"

#include <algorithm>
#include <cmath>
#include <string>

namespace impasto::capture {
namespace {

// BT.601 luma weights (ITU-R BT.601-7, §2.5.1): E'Y = 0.299 E'R + 0.587 E'G + 0.114 E'B.
constexpr double kKr = 0.299;
constexpr double kKb = 0.114;
constexpr double kKg = 1.0 - kKr - kKb;
// Limited-range quantisation (BT.601-7 §2.5.3): Y' = 219 E'Y + 16, C = 224 E'C + 128.
constexpr double kLumaOffset = 16.0;
constexpr double kLumaRange = 219.0;
constexpr double kChromaOffset = 128.0;
constexpr double kChromaRange = 224.0;

uint16_t ToU16(double unit) {
  // Out-of-gamut YCbCr (legal in BT.601) gives R'G'B' outside [0, 1]: clamp, never wrap.
  const double clamped = std::clamp(unit, 0.0, 1.0);
  return static_cast<uint16_t>(std::lround(clamped * 65535.0));
}

// Inverts E'Y = Kr R + Kg G + Kb B, E'Cb = (B − E'Y)/(2(1−Kb)), E'Cr = (R − E'Y)/(2(1−Kr)).
void YccToRgb(int y, int cb, int cr, uint16_t* rgb) {
  const double ey = (y - kLumaOffset) / kLumaRange;
  const double ecb = (cb - kChromaOffset) / kChromaRange;
  const double ecr = (cr - kChromaOffset) / kChromaRange;
  const double r = ey + 2.0 * (1.0 - kKr) * ecr;
  const double b = ey + 2.0 * (1.0 - kKb) * ecb;
  const double g = (ey - kKr * r - kKb * b) / kKg;
  rgb[0] = ToU16(r);
  rgb[1] = ToU16(g);
  rgb[2] = ToU16(b);
}

Status CheckGeometry(size_t size, int width, int height, size_t stride_bytes,
                     size_t bytes_per_pixel, const char* format) {
  if (width <= 0 || height <= 0) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "frame size " + std::to_string(width) + "x" + std::to_string(height) +
                         " is not positive", format);
  }
  if (stride_bytes < static_cast<size_t>(width) * bytes_per_pixel) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "stride " + std::to_string(stride_bytes) + " bytes is shorter than a row of " +
                         std::to_string(width) + " pixels", format);
  }
  const size_t needed = stride_bytes * (static_cast<size_t>(height) - 1) +
                        static_cast<size_t>(width) * bytes_per_pixel;
  if (size < needed) {
    return MakeError(ErrorCode::kOutOfRange,
                     "buffer holds " + std::to_string(size) + " bytes, frame needs " +
                         std::to_string(needed), format);
  }
  return OkStatus();
}

}  // namespace

Result<imaging::ImageU16> YuyvToRgb16(std::span<const uint8_t> data, int width, int height,
                                      size_t stride_bytes) {
  IMPASTO_RETURN_IF_ERROR(CheckGeometry(data.size(), width, height, stride_bytes, 2, "YUYV"));
  if (width % 2 != 0) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "width " + std::to_string(width) + " is odd; 4:2:2 pairs pixels", "YUYV");
  }
  imaging::ImageU16 out(width, height, 3);
  for (int y = 0; y < height; ++y) {
    const uint8_t* src = data.data() + stride_bytes * static_cast<size_t>(y);
    uint16_t* dst = out.row(y);
    for (int x = 0; x < width; x += 2, src += 4, dst += 6) {
      // One Cb/Cr pair is shared by the two pixels of a macropixel (4:2:2 co-sited).
      YccToRgb(src[0], src[1], src[3], dst);
      YccToRgb(src[2], src[1], src[3], dst + 3);
    }
  }
  return out;
}

Result<imaging::ImageU16> Rgb24ToRgb16(std::span<const uint8_t> data, int width, int height,
                                       size_t stride_bytes, bool bgr) {
  IMPASTO_RETURN_IF_ERROR(
      CheckGeometry(data.size(), width, height, stride_bytes, 3, bgr ? "BGR24" : "RGB24"));
  imaging::ImageU16 out(width, height, 3);
  // 257 = 65535/255: maps 0..255 onto 0..65535 with both ends exact (x·257 = x<<8 | x).
  constexpr uint16_t kScale = 257;
  for (int y = 0; y < height; ++y) {
    const uint8_t* src = data.data() + stride_bytes * static_cast<size_t>(y);
    uint16_t* dst = out.row(y);
    for (int x = 0; x < width; ++x, src += 3, dst += 3) {
      dst[0] = static_cast<uint16_t>((bgr ? src[2] : src[0]) * kScale);
      dst[1] = static_cast<uint16_t>(src[1] * kScale);
      dst[2] = static_cast<uint16_t>((bgr ? src[0] : src[2]) * kScale);
    }
  }
  return out;
}

}  // namespace impasto::capture
