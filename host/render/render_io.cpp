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

OIIO::ImageSpec SpecFor(int width, int height, OIIO::TypeDesc type, const WriteOptions& options,
                        bool integer_file) {
  OIIO::ImageSpec spec(width, height, 3, type);
  spec.attribute("oiio:ColorSpace", OiioColorSpace(options.space, integer_file));
  spec.attribute("ImageDescription", std::string("impasto render, ") +
                                         OutputSpaceName(options.space) +
                                         (integer_file && UsesSrgbTransfer(options.space)
                                              ? ", sRGB transfer"
                                              : ", linear"));
  spec.attribute("Software", "impasto render");
  return spec;
}

// Opens an OIIO writer on the atomic temporary of `path`, writes the pixels and commits.
// `pixel_type` is the file's own type: OIIO would rescale 16-bit codes handed as 8 bits.
Status WriteAtomically(const fs::path& path, const OIIO::ImageSpec& spec,
                       OIIO::TypeDesc pixel_type, const void* pixels) {
  AtomicOutput atomic(path);
  auto out = OIIO::ImageOutput::create(atomic.temp_path().string());
  if (!out) {
    return MakeError(ErrorCode::kUnsupported, "no OpenImageIO writer: " + OIIO::geterror(),
                     path.string());
  }
  IMPASTO_RETURN_IF_ERROR(WriteOne(out.get(), atomic.temp_path(), path, spec, pixel_type, pixels,
                                   OIIO::ImageOutput::Create));
  if (!out->close()) {
    return MakeError(ErrorCode::kIo, "close failed: " + out->geterror(), path.string());
  }
  return atomic.Commit();
}

// An integer file of `bits` (8 or 16) from codes of that depth.
Status WriteCodes(int width, int height, int bits, const void* codes, const fs::path& path,
                  const WriteOptions& options) {
  const bool png = Lower(path.extension().string()) == ".png";
  OIIO::ImageSpec spec = SpecFor(width, height,
                                 bits == 16 ? OIIO::TypeDesc::UINT16 : OIIO::TypeDesc::UINT8,
                                 options, true);
  if (!png) spec.attribute("compression", "zip");
  return WriteAtomically(path, spec, bits == 8 ? OIIO::TypeDesc::UINT8 : OIIO::TypeDesc::UINT16,
                         codes);
}

template <typename T>
Status WriteCodeImage(const imaging::Image<T>& codes, const fs::path& path,
                      const WriteOptions& options) {
  constexpr int kBits = sizeof(T) == 1 ? 8 : 16;
  IMPASTO_ASSIGN_OR_RETURN(const int file_bits, FileCodeBits(path, options));
  if (file_bits == 0) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "an EXR holds floats, not quantised codes (write the float frame)",
                     path.string());
  }
  if (file_bits != kBits) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "frame has " + std::to_string(kBits) + "-bit codes, the file takes " +
                         std::to_string(file_bits),
                     path.string());
  }
  if (codes.empty() || codes.channels() != 3) {
    return MakeError(ErrorCode::kInvalidArgument, "expected a non-empty 3-channel image",
                     path.string());
  }
  return WriteCodes(codes.width(), codes.height(), kBits, codes.data(), path, options);
}

}  // namespace

Result<int> FileCodeBits(const fs::path& path, const WriteOptions& options) {
  IMPASTO_RETURN_IF_ERROR(ValidateRenderPath(path));
  const std::string ext = Lower(path.extension().string());
  if (ext == ".exr") return 0;
  if (ext != ".png") return 16;  // TIFF is always 16-bit
  if (options.png_bits != 8 && options.png_bits != 16) {
    return MakeError(ErrorCode::kInvalidArgument, "PNG depth must be 8 or 16", "--bits");
  }
  return options.png_bits;
}

Status WriteRender(const imaging::ImageU8& codes, const fs::path& path,
                   const WriteOptions& options) {
  return WriteCodeImage(codes, path, options);
}

Status WriteRender(const imaging::ImageU16& codes, const fs::path& path,
                   const WriteOptions& options) {
  return WriteCodeImage(codes, path, options);
}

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
  IMPASTO_ASSIGN_OR_RETURN(const int bits, FileCodeBits(path, options));
  IMPASTO_RETURN_IF_ERROR(CheckFinite(image, path));
  if (bits == 0) {
    OIIO::ImageSpec spec =
        SpecFor(image.width(), image.height(), OIIO::TypeDesc::FLOAT, options, false);
    const auto chroma = Chromaticities(options.space);
    spec.attribute("chromaticities", OIIO::TypeDesc(OIIO::TypeDesc::FLOAT, 8), chroma.data());
    spec.attribute("compression", "zip");
    return WriteAtomically(path, spec, OIIO::TypeDesc::FLOAT, image.data());
  }
  const std::vector<uint16_t> q = Quantise(image, options.space, bits);
  if (bits == 16) return WriteCodes(image.width(), image.height(), 16, q.data(), path, options);
  const std::vector<uint8_t> narrow(q.begin(), q.end());
  return WriteCodes(image.width(), image.height(), 8, narrow.data(), path, options);
}

Status WriteAnimation(const std::vector<imaging::ImageF>& frames, const fs::path& path,
                      const WriteOptions& options, double frames_per_second) {
  if (frames.empty()) return MakeError(ErrorCode::kInvalidArgument, "no frames", path.string());
  std::vector<imaging::ImageU8> codes;
  codes.reserve(frames.size());
  for (const auto& f : frames) {
    IMPASTO_RETURN_IF_ERROR(CheckFinite(f, path));
    if (!f.SameShape(frames.front())) {
      return MakeError(ErrorCode::kInvalidArgument, "frames differ in size", path.string());
    }
    const std::vector<uint16_t> q = Quantise(f, options.space, 8);
    imaging::ImageU8& c = codes.emplace_back(f.width(), f.height(), 3);
    std::copy(q.begin(), q.end(), c.data());
  }
  return WriteAnimation(codes, path, options, frames_per_second);
}

Status WriteAnimation(const std::vector<imaging::ImageU8>& frames, const fs::path& path,
                      const WriteOptions& options, double frames_per_second) {
  if (frames.empty()) return MakeError(ErrorCode::kInvalidArgument, "no frames", path.string());
  for (const auto& f : frames) {
    if (f.empty() || f.channels() != 3) {
      return MakeError(ErrorCode::kInvalidArgument, "expected non-empty 3-channel frames",
                       path.string());
    }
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
    OIIO::ImageSpec spec =
        SpecFor(frames[i].width(), frames[i].height(), OIIO::TypeDesc::UINT8, eight, true);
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
    if (!out->write_image(OIIO::TypeDesc::UINT8, frames[i].data())) {
      return MakeError(ErrorCode::kIo, "write failed: " + out->geterror(), path.string());
    }
  }
  if (!out->close()) {
    return MakeError(ErrorCode::kIo, "close failed: " + out->geterror(), path.string());
  }
  return atomic.Commit();
}

}  // namespace impasto::render
