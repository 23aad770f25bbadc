#include "capture/v4l2_formats.h"

#include <linux/videodev2.h>

#include <algorithm>
#include <array>

namespace impasto::capture::v4l2 {
namespace {

constexpr PixelFormat Bayer(uint32_t fourcc, const char* name, BayerOrder order, int bits) {
  return PixelFormat{fourcc, name, FormatKind::kBayer, order, bits, bits == 8 ? 1 : 2};
}

// Raw first within this table, deepest first; the processed formats after.
constexpr std::array kFormats = {
    Bayer(V4L2_PIX_FMT_SRGGB16, "SRGGB16", BayerOrder::kRggb, 16),
    Bayer(V4L2_PIX_FMT_SGRBG16, "SGRBG16", BayerOrder::kGrbg, 16),
    Bayer(V4L2_PIX_FMT_SGBRG16, "SGBRG16", BayerOrder::kGbrg, 16),
    Bayer(V4L2_PIX_FMT_SBGGR16, "SBGGR16", BayerOrder::kBggr, 16),
    Bayer(V4L2_PIX_FMT_SRGGB12, "SRGGB12", BayerOrder::kRggb, 12),
    Bayer(V4L2_PIX_FMT_SGRBG12, "SGRBG12", BayerOrder::kGrbg, 12),
    Bayer(V4L2_PIX_FMT_SGBRG12, "SGBRG12", BayerOrder::kGbrg, 12),
    Bayer(V4L2_PIX_FMT_SBGGR12, "SBGGR12", BayerOrder::kBggr, 12),
    Bayer(V4L2_PIX_FMT_SRGGB10, "SRGGB10", BayerOrder::kRggb, 10),
    Bayer(V4L2_PIX_FMT_SGRBG10, "SGRBG10", BayerOrder::kGrbg, 10),
    Bayer(V4L2_PIX_FMT_SGBRG10, "SGBRG10", BayerOrder::kGbrg, 10),
    Bayer(V4L2_PIX_FMT_SBGGR10, "SBGGR10", BayerOrder::kBggr, 10),
    Bayer(V4L2_PIX_FMT_SRGGB8, "SRGGB8", BayerOrder::kRggb, 8),
    Bayer(V4L2_PIX_FMT_SGRBG8, "SGRBG8", BayerOrder::kGrbg, 8),
    Bayer(V4L2_PIX_FMT_SGBRG8, "SGBRG8", BayerOrder::kGbrg, 8),
    Bayer(V4L2_PIX_FMT_SBGGR8, "SBGGR8", BayerOrder::kBggr, 8),
    PixelFormat{V4L2_PIX_FMT_RGB24, "RGB3", FormatKind::kRgb24, BayerOrder::kRggb, 8, 3},
    PixelFormat{V4L2_PIX_FMT_BGR24, "BGR3", FormatKind::kBgr24, BayerOrder::kRggb, 8, 3},
    PixelFormat{V4L2_PIX_FMT_YUYV, "YUYV", FormatKind::kYuyv, BayerOrder::kRggb, 8, 2},
};

}  // namespace

const PixelFormat* FindPixelFormat(uint32_t fourcc) {
  for (const PixelFormat& f : kFormats) {
    if (f.fourcc == fourcc) return &f;
  }
  return nullptr;
}

std::vector<const PixelFormat*> PreferenceOrder(bool prefer_raw) {
  std::vector<const PixelFormat*> raw, processed;
  for (const PixelFormat& f : kFormats)
    (f.kind == FormatKind::kBayer ? raw : processed).push_back(&f);
  std::vector<const PixelFormat*> out = prefer_raw ? raw : processed;
  const auto& rest = prefer_raw ? processed : raw;
  out.insert(out.end(), rest.begin(), rest.end());
  return out;
}

std::string FourccName(uint32_t fourcc) {
  std::string s(4, '?');
  for (int i = 0; i < 4; ++i) {
    const char c = static_cast<char>((fourcc >> (8 * i)) & 0xff);
    if (c >= 0x20 && c < 0x7f) s[i] = c;
  }
  return s;
}

Result<imaging::ImageU16> ConvertFrame(const PixelFormat& format, std::span<const uint8_t> bytes,
                                       int width, int height, size_t stride_bytes,
                                       const std::string& device) {
  Result<imaging::ImageU16> image = [&]() -> Result<imaging::ImageU16> {
    switch (format.kind) {
      case FormatKind::kYuyv:
        return YuyvToRgb16(bytes, width, height, stride_bytes);
      case FormatKind::kRgb24:
      case FormatKind::kBgr24:
        return Rgb24ToRgb16(bytes, width, height, stride_bytes, format.kind == FormatKind::kBgr24);
      case FormatKind::kBayer:
        return BayerToRgb16(bytes, width, height, stride_bytes, format.bayer, format.bits);
    }
    return MakeError(ErrorCode::kInternal, "unhandled format kind");
  }();
  if (!image.ok()) {
    return MakeError(image.error().code,
                     std::string(format.name) + " frame: " + image.error().message, device);
  }
  return image;
}

}  // namespace impasto::capture::v4l2
