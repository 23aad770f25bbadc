#include "render/render_io.h"

#include <algorithm>
#include <cmath>
#include <string>

#include <OpenImageIO/imageio.h>

#include "common/atomic_file.h"
#include "spectral/colour.h"

namespace impasto::render {

namespace fs = std::filesystem;

namespace {

std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

Status CheckFinite(const imaging::ImageF& image, const fs::path& path) {
  if (image.empty() || image.channels() != 3) {
    return MakeError(ErrorCode::kInvalidArgument, "expected a non-empty 3-channel image",
                     path.string());
  }
  for (float v : image.samples()) {
    if (!std::isfinite(v)) {
      return MakeError(ErrorCode::kNumerical, "image holds NaN/Inf; nothing written",
                       path.string());
    }
  }
  return OkStatus();
}

// Chromaticities (x, y) of R, G, B and white: ITU-R BT.709-6, SMPTE EG 432-1, and for XYZ
// the CIE primaries with the equal-energy white (OpenEXR TechnicalIntroduction, "XYZ").
std::array<float, 8> Chromaticities(OutputSpace space) {
  switch (space) {
    case OutputSpace::kDisplayP3:
      return {0.680f, 0.320f, 0.265f, 0.690f, 0.150f, 0.060f, 0.3127f, 0.3290f};
    case OutputSpace::kXyz:
      return {1.0f, 0.0f, 0.0f, 1.0f, 0.0f, 0.0f, 1.0f / 3, 1.0f / 3};
    default:
      return {0.64f, 0.33f, 0.30f, 0.60f, 0.15f, 0.06f, 0.3127f, 0.3290f};
  }
}

const char* OiioColorSpace(OutputSpace space, bool integer_file) {
  switch (space) {
    case OutputSpace::kSrgb: return integer_file ? "sRGB" : "lin_srgb";
    case OutputSpace::kDisplayP3: return integer_file ? "Display P3" : "lin_p3";
    case OutputSpace::kLinearRec709: return "lin_srgb";
    case OutputSpace::kXyz: return "CIE XYZ";
  }
  return "";
}

Status WriteOne(OIIO::ImageOutput* out, const fs::path& temp, const fs::path& target,
                const OIIO::ImageSpec& spec, OIIO::TypeDesc pixel_type, const void* pixels,
                OIIO::ImageOutput::OpenMode mode) {
  if (!out->open(temp.string(), spec, mode)) {
    return MakeError(ErrorCode::kIo, "cannot create: " + out->geterror(), target.string());
  }
  if (!out->write_image(pixel_type, pixels)) {
    return MakeError(ErrorCode::kIo, "write failed: " + out->geterror(), target.string());
  }
  return OkStatus();
}

OIIO::ImageSpec SpecFor(const imaging::ImageF& image, OIIO::TypeDesc type,
                        const WriteOptions& options, bool integer_file) {
  OIIO::ImageSpec spec(image.width(), image.height(), 3, type);
  spec.attribute("oiio:ColorSpace", OiioColorSpace(options.space, integer_file));
  spec.attribute("ImageDescription", std::string("impasto render, ") +
                                         OutputSpaceName(options.space) +
                                         (integer_file && UsesSrgbTransfer(options.space)
                                              ? ", sRGB transfer"
                                              : ", linear"));
  spec.attribute("Software", "impasto render");
  return spec;
}

}  // namespace

std::vector<uint16_t> Quantise(const imaging::ImageF& image, OutputSpace space, int bits) {
  const double max = bits == 16 ? 65535.0 : 255.0;
  const bool transfer = UsesSrgbTransfer(space);
  std::vector<uint16_t> q(image.sample_count());
  const float* p = image.data();
  for (size_t i = 0; i < q.size(); ++i) {
    double v = std::clamp(static_cast<double>(p[i]), 0.0, 1.0);
    if (transfer) v = spectral::SrgbEncode(v);
    q[i] = static_cast<uint16_t>(std::lround(std::clamp(v, 0.0, 1.0) * max));
  }
  return q;
}

Status ValidateRenderPath(const fs::path& path) {
  const std::string ext = Lower(path.extension().string());
  if (ext != ".png" && ext != ".tif" && ext != ".tiff" && ext != ".exr") {
    return MakeError(ErrorCode::kUnsupported,
                     "unknown output format '" + ext + "' (use .png, .tif, .tiff or .exr)",
                     path.string());
  }
  return OkStatus();
}

Status WriteRender(const imaging::ImageF& image, const fs::path& path,
                   const WriteOptions& options) {
  IMPASTO_RETURN_IF_ERROR(ValidateRenderPath(path));
  IMPASTO_RETURN_IF_ERROR(CheckFinite(image, path));
  const std::string ext = Lower(path.extension().string());
  const bool png = ext == ".png", exr = ext == ".exr";
  if (png && options.png_bits != 8 && options.png_bits != 16) {
    return MakeError(ErrorCode::kInvalidArgument, "PNG depth must be 8 or 16", "--bits");
  }
  AtomicOutput atomic(path);
  auto out = OIIO::ImageOutput::create(atomic.temp_path().string());
  if (!out) {
    return MakeError(ErrorCode::kUnsupported, "no OpenImageIO writer: " + OIIO::geterror(),
                     path.string());
  }
  if (exr) {
    OIIO::ImageSpec spec = SpecFor(image, OIIO::TypeDesc::FLOAT, options, false);
    const auto chroma = Chromaticities(options.space);
    spec.attribute("chromaticities", OIIO::TypeDesc(OIIO::TypeDesc::FLOAT, 8), chroma.data());
    spec.attribute("compression", "zip");
    IMPASTO_RETURN_IF_ERROR(WriteOne(out.get(), atomic.temp_path(), path, spec,
                                     OIIO::TypeDesc::FLOAT, image.data(),
                                     OIIO::ImageOutput::Create));
  } else {
    const int bits = png ? options.png_bits : 16;
    const std::vector<uint16_t> q = Quantise(image, options.space, bits);
    OIIO::ImageSpec spec =
        SpecFor(image, bits == 16 ? OIIO::TypeDesc::UINT16 : OIIO::TypeDesc::UINT8, options, true);
    if (!png) spec.attribute("compression", "zip");
    // Hand OIIO the codes in the file's own type: it would rescale 16-bit codes to 8 bits.
    std::vector<uint8_t> narrow(q.begin(), bits == 8 ? q.end() : q.begin());
    IMPASTO_RETURN_IF_ERROR(WriteOne(
        out.get(), atomic.temp_path(), path, spec,
        bits == 8 ? OIIO::TypeDesc::UINT8 : OIIO::TypeDesc::UINT16,
        bits == 8 ? static_cast<const void*>(narrow.data()) : static_cast<const void*>(q.data()),
        OIIO::ImageOutput::Create));
  }
  if (!out->close()) {
    return MakeError(ErrorCode::kIo, "close failed: " + out->geterror(), path.string());
  }
  return atomic.Commit();
}

Status WriteAnimation(const std::vector<imaging::ImageF>& frames, const fs::path& path,
                      const WriteOptions& options, double frames_per_second) {
  if (frames.empty()) return MakeError(ErrorCode::kInvalidArgument, "no frames", path.string());
  for (const auto& f : frames) {
    IMPASTO_RETURN_IF_ERROR(CheckFinite(f, path));
    if (!f.SameShape(frames.front())) {
      return MakeError(ErrorCode::kInvalidArgument, "frames differ in size", path.string());
    }
  }
  if (Lower(path.extension().string()) != ".gif") {
    return MakeError(ErrorCode::kUnsupported, "animations are written as .gif", path.string());
  }
  AtomicOutput atomic(path);
  auto out = OIIO::ImageOutput::create(atomic.temp_path().string());
  if (!out || !out->supports("multiimage") || !out->supports("appendsubimage")) {
    return MakeError(ErrorCode::kUnsupported,
                     "this OpenImageIO cannot write multi-frame GIF files", path.string());
  }
  std::vector<OIIO::ImageSpec> specs;
  WriteOptions eight = options;
  eight.png_bits = 8;
  for (size_t i = 0; i < frames.size(); ++i) {
    OIIO::ImageSpec spec = SpecFor(frames[i], OIIO::TypeDesc::UINT8, eight, true);
    const int fps[2] = {static_cast<int>(std::lround(frames_per_second * 100)), 100};
    spec.attribute("FramesPerSecond", OIIO::TypeRational, fps);
    spec.attribute("gif:LoopCount", 0);  // 0 = loop forever
    specs.push_back(spec);
  }
  if (!out->open(atomic.temp_path().string(), static_cast<int>(specs.size()), specs.data())) {
    return MakeError(ErrorCode::kIo, "cannot create: " + out->geterror(), path.string());
  }
  for (size_t i = 0; i < frames.size(); ++i) {
    if (i > 0 && !out->open(atomic.temp_path().string(), specs[i],
                            OIIO::ImageOutput::AppendSubimage)) {
      return MakeError(ErrorCode::kIo, "cannot append frame: " + out->geterror(), path.string());
    }
    const std::vector<uint16_t> q = Quantise(frames[i], options.space, 8);
    std::vector<uint8_t> bytes(q.begin(), q.end());
    if (!out->write_image(OIIO::TypeDesc::UINT8, bytes.data())) {
      return MakeError(ErrorCode::kIo, "write failed: " + out->geterror(), path.string());
    }
  }
  if (!out->close()) {
    return MakeError(ErrorCode::kIo, "close failed: " + out->geterror(), path.string());
  }
  return atomic.Commit();
}

}  // namespace impasto::render
