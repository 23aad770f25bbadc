#include "capture/pixel_convert.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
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
    return MakeError(
        ErrorCode::kInvalidArgument,
        "frame size " + std::to_string(width) + "x" + std::to_string(height) + " is not positive",
        format);
  }
  if (stride_bytes < static_cast<size_t>(width) * bytes_per_pixel) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "stride " + std::to_string(stride_bytes) + " bytes is shorter than a row of " +
                         std::to_string(width) + " pixels",
                     format);
  }
  const size_t needed = stride_bytes * (static_cast<size_t>(height) - 1) +
                        static_cast<size_t>(width) * bytes_per_pixel;
  if (size < needed) {
    return MakeError(
        ErrorCode::kOutOfRange,
        "buffer holds " + std::to_string(size) + " bytes, frame needs " + std::to_string(needed),
        format);
  }
  return OkStatus();
}

// OpenCV names a Bayer layout by the 2x2 tile that starts at pixel (1, 1), one row and one
// column in, so V4L2's RGGB (tile at (0, 0)) is OpenCV's "BG" (see the imgproc docs'
// "Bayer -> RGB" figure); the unit tests pin each mapping with a flat colour.
int OpenCvBayerToRgbCode(BayerOrder order) {
  switch (order) {
    case BayerOrder::kRggb:
      return cv::COLOR_BayerBG2RGB;
    case BayerOrder::kGrbg:
      return cv::COLOR_BayerGB2RGB;
    case BayerOrder::kGbrg:
      return cv::COLOR_BayerGR2RGB;
    case BayerOrder::kBggr:
      return cv::COLOR_BayerRG2RGB;
  }
  return cv::COLOR_BayerBG2RGB;
}

// The mosaic widened to 16 bits, one sample per pixel; a sample above full scale is an error
// (the driver's format is not what it says, or the wrong bit depth was chosen).
Result<cv::Mat> WidenMosaic(std::span<const uint8_t> data, int width, int height,
                            size_t stride_bytes, int bits, const std::string& format) {
  cv::Mat mosaic(height, width, CV_16UC1);
  const uint32_t full_scale = (1u << bits) - 1u;
  for (int y = 0; y < height; ++y) {
    const uint8_t* src = data.data() + stride_bytes * static_cast<size_t>(y);
    uint16_t* dst = mosaic.ptr<uint16_t>(y);
    for (int x = 0; x < width; ++x) {
      uint32_t code =
          bits == 8 ? src[x] : static_cast<uint32_t>(src[2 * x] | (src[2 * x + 1] << 8));
      if (code > full_scale) {
        return MakeError(ErrorCode::kOutOfRange,
                         "pixel (" + std::to_string(x) + ", " + std::to_string(y) + ") holds " +
                             std::to_string(code) + ", above the " + std::to_string(bits) +
                             "-bit full scale " + std::to_string(full_scale),
                         format);
      }
      dst[x] = WidenTo16(code, bits);
    }
  }
  return mosaic;
}

}  // namespace

uint16_t WidenTo16(uint32_t code, int bits) {
  assert(bits >= 1 && bits <= 16);
  // Repeat the code's bit pattern downwards until all 16 bits are filled.
  uint32_t out = 0;
  for (int shift = 16 - bits; shift > -bits; shift -= bits) {
    out |= shift >= 0 ? code << shift : code >> -shift;
  }
  return static_cast<uint16_t>(out & 0xffffu);
}

Result<imaging::ImageU16> BayerToRgb16(std::span<const uint8_t> data, int width, int height,
                                       size_t stride_bytes, BayerOrder order, int bits) {
  const std::string format = "Bayer " + std::to_string(bits) + "-bit";
  if (bits != 8 && bits != 10 && bits != 12 && bits != 16) {
    return MakeError(ErrorCode::kUnsupported,
                     std::to_string(bits) + " bits per sample (expected 8, 10, 12 or 16)", format);
  }
  const size_t bytes_per_sample = bits == 8 ? 1 : 2;
  IMPASTO_RETURN_IF_ERROR(
      CheckGeometry(data.size(), width, height, stride_bytes, bytes_per_sample, format.c_str()));
  if (width % 2 != 0 || height % 2 != 0) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "frame size " + std::to_string(width) + "x" + std::to_string(height) +
                         " is not whole 2x2 Bayer tiles",
                     format);
  }
  IMPASTO_ASSIGN_OR_RETURN(cv::Mat mosaic,
                           WidenMosaic(data, width, height, stride_bytes, bits, format));
  imaging::ImageU16 out(width, height, 3);
  // Demosaic straight into the output raster (interleaved RGB rows, no padding).
  cv::Mat rgb(height, width, CV_16UC3, out.data());
  cv::demosaicing(mosaic, rgb, OpenCvBayerToRgbCode(order));
  assert(rgb.data == reinterpret_cast<uchar*>(out.data()));
  return out;
}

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
