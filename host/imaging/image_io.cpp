#include "imaging/image_io.h"

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <memory>
#include <optional>
#include <string_view>
#include <system_error>
#include <vector>

#include "common/atomic_file.h"
#include "imaging/tiff_read.h"

namespace impasto::imaging {
namespace fs = std::filesystem;

namespace {

std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

// OIIO keeps a per-thread error string; fetch it (and clear it) for our message.
std::string OiioError(const OIIO::ImageInput* in) {
  std::string msg = in != nullptr ? in->geterror() : std::string();
  if (msg.empty()) msg = OIIO::geterror();
  if (msg.empty()) msg = "unknown OpenImageIO error";
  return msg;
}

Result<std::unique_ptr<OIIO::ImageInput>> OpenInput(const fs::path& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) {
    return MakeError(ErrorCode::kNotFound, "image file does not exist", path.string());
  }
  if (fs::is_directory(path, ec)) {
    return MakeError(ErrorCode::kInvalidArgument, "expected an image file, found a directory",
                     path.string());
  }
  auto in = OIIO::ImageInput::open(path.string());
  if (!in) {
    return MakeError(ErrorCode::kParse, "cannot open as an image: " + OiioError(nullptr),
                     path.string());
  }
  const OIIO::ImageSpec& spec = in->spec();
  if (spec.width <= 0 || spec.height <= 0 || spec.nchannels <= 0 || spec.depth != 1) {
    return MakeError(ErrorCode::kParse,
                     "unsupported image geometry (" + std::to_string(spec.width) + "x" +
                         std::to_string(spec.height) + "x" + std::to_string(spec.nchannels) +
                         ", depth " + std::to_string(spec.depth) + ")",
                     path.string());
  }
  return in;
}

// Integer formats: the largest code of the stored depth.
bool IsIntegerFormat(const OIIO::TypeDesc& t) {
  return t.basetype == OIIO::TypeDesc::UINT8 || t.basetype == OIIO::TypeDesc::UINT16 ||
         t.basetype == OIIO::TypeDesc::INT8 || t.basetype == OIIO::TypeDesc::INT16 ||
         t.basetype == OIIO::TypeDesc::UINT32 || t.basetype == OIIO::TypeDesc::INT32;
}

bool IsTiffPath(const fs::path& path) {
  const std::string ext = Lower(path.extension().string());
  return ext == ".tif" || ext == ".tiff";
}

// A TIFF in a layout tiff_read.h reads: every strip decoded and checked.  nullopt when the
// layout is not one it reads (the caller then uses OpenImageIO, after CheckTiffExtent).
Result<std::optional<TiffSamples>> ReadCheckedTiff(const fs::path& path) {
  auto s = ReadTiffSamples(path);
  if (s.ok()) return std::optional<TiffSamples>(std::move(s).value());
  if (s.error().code != ErrorCode::kUnsupported) return s.error();
  IMPASTO_RETURN_IF_ERROR(CheckTiffExtent(path));
  return std::optional<TiffSamples>();
}

std::vector<uint16_t> SrgbDecodeTable(int levels) {
  std::vector<uint16_t> table(static_cast<size_t>(levels));
  const double max_code = levels - 1;
  for (int v = 0; v < levels; ++v) {
    const double linear = SrgbToLinear(v / max_code);
    table[static_cast<size_t>(v)] = static_cast<uint16_t>(std::lround(linear * 65535.0));
  }
  return table;
}

}  // namespace

double SrgbToLinear(double encoded) {
  // IEC 61966-2-1:1999 §5.2, eq. (5): linear segment below 0.04045, else ((V+0.055)/1.055)^2.4.
  const double v = std::clamp(encoded, 0.0, 1.0);
  return v <= 0.04045 ? v / 12.92 : std::pow((v + 0.055) / 1.055, 2.4);
}

double LinearToSrgb(double linear) {
  // IEC 61966-2-1:1999 §5.3 (the inverse): 12.92·L below 0.0031308, else 1.055 L^(1/2.4) − 0.055.
  const double l = std::clamp(linear, 0.0, 1.0);
  return l <= 0.0031308 ? 12.92 * l : 1.055 * std::pow(l, 1.0 / 2.4) - 0.055;
}

Result<ImageInfo> ReadImageInfo(const fs::path& path) {
  IMPASTO_ASSIGN_OR_RETURN(auto in, OpenInput(path));
  const OIIO::ImageSpec& spec = in->spec();
  ImageInfo info;
  info.width = spec.width;
  info.height = spec.height;
  info.channels = spec.nchannels;
  info.bits_per_sample = spec.get_int_attribute("oiio:BitsPerSample",
                                                static_cast<int>(spec.format.size() * 8));
  info.is_float = spec.format.is_floating_point();
  info.format = in->format_name();
  info.color_space = spec.get_string_attribute("oiio:ColorSpace");
  in->close();
  return info;
}

// 8-bit codes widened exactly (v x 257), or through the sRGB table when asked.
std::array<uint16_t, 256> WidenTable(bool srgb_decode) {
  std::array<uint16_t, 256> widen{};
  if (srgb_decode) {
    const auto table = SrgbDecodeTable(256);
    std::copy(table.begin(), table.end(), widen.begin());
  } else {
    for (int v = 0; v < 256; ++v) widen[static_cast<size_t>(v)] = static_cast<uint16_t>(v * 257);
  }
  return widen;
}

Result<ImageU16> ReadImageU16(const fs::path& path, const ImageReadOptions& options) {
  if (IsTiffPath(path)) {
    IMPASTO_ASSIGN_OR_RETURN(std::optional<TiffSamples> t, ReadCheckedTiff(path));
    if (t) {
      ImageU16 image(t->width, t->height, t->channels);
      uint16_t* out = image.data();
      if (t->bits == 8) {
        const auto widen = WidenTable(options.srgb_decode);
        for (size_t i = 0; i < t->bytes.size(); ++i) out[i] = widen[t->bytes[i]];
      } else {
        std::copy(t->words.begin(), t->words.end(), out);
        if (options.srgb_decode) {
          const auto table = SrgbDecodeTable(65536);
          for (uint16_t& v : image.samples()) v = table[v];
        }
      }
      return image;
    }
  }
  IMPASTO_ASSIGN_OR_RETURN(auto in, OpenInput(path));
  const OIIO::ImageSpec spec = in->spec();
  ImageU16 image(spec.width, spec.height, spec.nchannels);
  const bool eight_bit = spec.format == OIIO::TypeDesc::UINT8;
  if (eight_bit) {
    std::vector<uint8_t> bytes(image.sample_count());
    if (!in->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::UINT8, bytes.data())) {
      return MakeError(ErrorCode::kParse, "cannot read pixels: " + OiioError(in.get()),
                       path.string());
    }
    // Exact widening v × 257 (0 -> 0, 255 -> 65535); the sRGB table replaces it when asked.
    const auto widen = WidenTable(options.srgb_decode);
    uint16_t* out = image.data();
    for (size_t i = 0; i < bytes.size(); ++i) out[i] = widen[bytes[i]];
  } else {
    // 16-bit files read as stored; other depths are converted by OIIO (float clamped to
    // [0, 1] and scaled by 65535).
    if (!in->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::UINT16, image.data())) {
      return MakeError(ErrorCode::kParse, "cannot read pixels: " + OiioError(in.get()),
                       path.string());
    }
    if (options.srgb_decode && IsIntegerFormat(spec.format)) {
      const auto table = SrgbDecodeTable(65536);
      for (uint16_t& v : image.samples()) v = table[v];
    }
  }
  in->close();
  return image;
}

Result<ImageF> ReadImageF(const fs::path& path, const ImageReadOptions& options) {
  if (IsTiffPath(path)) {
    IMPASTO_ASSIGN_OR_RETURN(std::optional<TiffSamples> t, ReadCheckedTiff(path));
    if (t) {
      // As OpenImageIO converts integers: code / max code.
      ImageF image(t->width, t->height, t->channels);
      float* out = image.data();
      if (t->bits == 8) {
        for (size_t i = 0; i < t->bytes.size(); ++i) out[i] = t->bytes[i] / 255.0f;
      } else {
        for (size_t i = 0; i < t->words.size(); ++i) out[i] = t->words[i] / 65535.0f;
      }
      if (options.srgb_decode) {
        for (float& v : image.samples()) v = static_cast<float>(SrgbToLinear(v));
      }
      return image;
    }
  }
  IMPASTO_ASSIGN_OR_RETURN(auto in, OpenInput(path));
  const OIIO::ImageSpec spec = in->spec();
  ImageF image(spec.width, spec.height, spec.nchannels);
  if (!in->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::FLOAT, image.data())) {
    return MakeError(ErrorCode::kParse, "cannot read pixels: " + OiioError(in.get()),
                     path.string());
  }
  in->close();
  const bool integer = IsIntegerFormat(spec.format);
  for (float& v : image.samples()) {
    if (!std::isfinite(v)) {
      return MakeError(ErrorCode::kOutOfRange, "image holds NaN or Inf samples", path.string());
    }
    if (options.srgb_decode && integer) v = static_cast<float>(SrgbToLinear(v));
  }
  return image;
}

namespace {

enum class Container { kPng, kTiff, kExr };

Result<Container> ContainerFor(const fs::path& path, bool allow_exr) {
  const std::string ext = Lower(path.extension().string());
  if (ext == ".png") return Container::kPng;
  if (ext == ".tif" || ext == ".tiff") return Container::kTiff;
  if (ext == ".exr" && allow_exr) return Container::kExr;
  return MakeError(ErrorCode::kInvalidArgument,
                   "unsupported output extension '" + ext + "' (use " +
                       (allow_exr ? ".png, .tif, .tiff or .exr" : ".png, .tif or .tiff") + ")",
                   path.string());
}

// Writes `pixels` (interleaved, of type `pixel_type`) into a file of sample type `file_type`.
Status WritePixels(const fs::path& path, int width, int height, int channels,
                   OIIO::TypeDesc file_type, OIIO::TypeDesc pixel_type, const void* pixels,
                   Container container, ColorTag color) {
  if (width <= 0 || height <= 0 || channels <= 0) {
    return MakeError(ErrorCode::kInvalidArgument, "refusing to write an empty image",
                     path.string());
  }
  AtomicOutput atomic(path);
  const std::string temp = atomic.temp_path().string();
  auto out = OIIO::ImageOutput::create(temp);
  if (!out) {
    return MakeError(ErrorCode::kUnsupported,
                     "no OpenImageIO writer for this file: " + OIIO::geterror(), path.string());
  }
  OIIO::ImageSpec spec(width, height, channels, file_type);
  // OIIO maps "Linear" to a PNG gAMA of 1.0 and "sRGB" to the sRGB chunk; TIFF and EXR keep
  // it as a string attribute that OIIO (and oiiotool) read back.
  spec.attribute("oiio:ColorSpace", color == ColorTag::kSrgb ? "sRGB" : "Linear");
  if (container == Container::kTiff || container == Container::kExr) {
    spec.attribute("compression", "zip");
  }
  if (container == Container::kPng) {
    // zlib level 3: frames are large and written by the simulator in bulk; level 6 (the
    // default) costs about twice the time for a few percent of size.
    spec.attribute("png:compressionLevel", 3);
  }
  if (!out->open(temp, spec)) {
    return MakeError(ErrorCode::kIo, "cannot create: " + out->geterror(), path.string());
  }
  if (!out->write_image(pixel_type, pixels)) {
    const std::string why = out->geterror();
    out->close();
    return MakeError(ErrorCode::kIo, "write failed: " + why, path.string());
  }
  if (!out->close()) {
    return MakeError(ErrorCode::kIo, "closing failed: " + out->geterror(), path.string());
  }
  return atomic.Commit();
}

}  // namespace

Status WriteImage(const ImageU16& image, const fs::path& path, const ImageWriteOptions& options) {
  IMPASTO_ASSIGN_OR_RETURN(const Container container, ContainerFor(path, /*allow_exr=*/false));
  if (options.bit_depth == 16) {
    return WritePixels(path, image.width(), image.height(), image.channels(),
                       OIIO::TypeDesc::UINT16, OIIO::TypeDesc::UINT16, image.data(), container,
                       options.color);
  }
  if (options.bit_depth != 8 || container != Container::kPng) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "bit depth " + std::to_string(options.bit_depth) +
                         " not supported here (16, or 8 for PNG)",
                     path.string());
  }
  // round(v / 257): the exact inverse of the ×257 widening on read for every 8-bit code.
  std::vector<uint8_t> bytes(image.sample_count());
  const uint16_t* in = image.data();
  for (size_t i = 0; i < bytes.size(); ++i) {
    bytes[i] = static_cast<uint8_t>((static_cast<uint32_t>(in[i]) + 128u) / 257u);
  }
  return WritePixels(path, image.width(), image.height(), image.channels(), OIIO::TypeDesc::UINT8,
                     OIIO::TypeDesc::UINT8, bytes.data(), container, options.color);
}

Status WriteImage(const ImageF& image, const fs::path& path, const ImageWriteOptions& options) {
  IMPASTO_ASSIGN_OR_RETURN(const Container container, ContainerFor(path, /*allow_exr=*/true));
  for (const float v : image.samples()) {
    if (!std::isfinite(v)) {
      return MakeError(ErrorCode::kOutOfRange, "refusing to write NaN or Inf samples",
                       path.string());
    }
  }
  if (container == Container::kExr) {
    return WritePixels(path, image.width(), image.height(), image.channels(),
                       OIIO::TypeDesc::FLOAT, OIIO::TypeDesc::FLOAT, image.data(), container,
                       options.color);
  }
  if (options.bit_depth != 16 && !(options.bit_depth == 8 && container == Container::kPng)) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "bit depth " + std::to_string(options.bit_depth) +
                         " not supported here (16, or 8 for PNG)",
                     path.string());
  }
  const double scale = options.bit_depth == 16 ? 65535.0 : 255.0;
  const OIIO::TypeDesc type =
      options.bit_depth == 16 ? OIIO::TypeDesc::UINT16 : OIIO::TypeDesc::UINT8;
  std::vector<uint16_t> codes(image.sample_count());
  const float* in = image.data();
  for (size_t i = 0; i < codes.size(); ++i) {
    const double v = std::clamp(static_cast<double>(in[i]), 0.0, 1.0);
    codes[i] = static_cast<uint16_t>(std::lround(v * scale));
  }
  if (options.bit_depth == 16) {
    return WritePixels(path, image.width(), image.height(), image.channels(), type, type,
                       codes.data(), container, options.color);
  }
  std::vector<uint8_t> bytes(codes.begin(), codes.end());
  return WritePixels(path, image.width(), image.height(), image.channels(), type, type,
                     bytes.data(), container, options.color);
}

}  // namespace impasto::imaging
