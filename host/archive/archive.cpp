#include "archive/archive.h"

#include <OpenImageIO/imageio.h>

#include <array>
#include <cmath>
#include <string>
#include <system_error>
#include <vector>

#include <nlohmann/json.hpp>

#include "archive/archive_header.h"
#include "common/atomic_file.h"

namespace impasto::archive {
namespace fs = std::filesystem;

namespace {

// Channel order in our interleaved buffer.  OpenEXR stores channels sorted by name, so the
// reader looks them up by name, never by position.
constexpr std::array<const char*, 6> kChannelNames = {"N.X", "N.Y", "S.0", "S.1", "S.2", "Q"};
constexpr int kNumChannels = static_cast<int>(kChannelNames.size());

// |(N.X, N.Y)|² may exceed 1 by float rounding of a unit normal: a unit vector rounded to
// float has x² + y² ≤ 1 + 2⁻²² or so; 1e-6 leaves margin and still catches real garbage.
constexpr double kUnitSlack = 1e-6;

std::array<const imaging::ImageF*, kNumChannels> Planes(const Archive& a) {
  return {&a.normal_x, &a.normal_y, &a.coefficients[0], &a.coefficients[1], &a.coefficients[2],
          &a.confidence};
}
std::array<imaging::ImageF*, kNumChannels> Planes(Archive& a) {
  return {&a.normal_x, &a.normal_y, &a.coefficients[0], &a.coefficients[1], &a.coefficients[2],
          &a.confidence};
}

// Per-pixel checks shared by the writer and the reader; `where` names the file.
Status ValidatePixels(const Archive& a, const std::string& where) {
  const auto planes = Planes(a);
  const int w = a.normal_x.width();
  const int h = a.normal_x.height();
  if (w <= 0 || h <= 0) return MakeError(ErrorCode::kInvalidArgument, "archive is empty", where);
  for (int c = 0; c < kNumChannels; ++c) {
    const imaging::ImageF& p = *planes[static_cast<size_t>(c)];
    if (p.width() != w || p.height() != h || p.channels() != 1) {
      return MakeError(ErrorCode::kInvalidArgument,
                       std::string("plane ") + kChannelNames[static_cast<size_t>(c)] +
                           " is not a single-channel " + std::to_string(w) + "x" +
                           std::to_string(h) + " image like N.X",
                       where);
    }
  }
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const auto at = [&](int c) { return planes[static_cast<size_t>(c)]->at(x, y); };
      for (int c = 0; c < kNumChannels; ++c) {
        if (!std::isfinite(at(c))) {
          return MakeError(ErrorCode::kOutOfRange,
                           std::string("NaN or Inf in channel ") +
                               kChannelNames[static_cast<size_t>(c)] + " at pixel (" +
                               std::to_string(x) + ", " + std::to_string(y) + ")",
                           where);
        }
      }
      const double nx = at(0), ny = at(1), q = at(5);
      if (nx * nx + ny * ny > 1.0 + kUnitSlack) {
        return MakeError(ErrorCode::kOutOfRange,
                         "|(N.X, N.Y)| > 1 at pixel (" + std::to_string(x) + ", " +
                             std::to_string(y) + "): not a unit normal",
                         where);
      }
      if (q < 0.0 || q > 1.0) {
        return MakeError(ErrorCode::kOutOfRange,
                         "confidence Q outside [0, 1] at pixel (" + std::to_string(x) + ", " +
                             std::to_string(y) + ")",
                         where);
      }
    }
  }
  return OkStatus();
}

Status ValidateGlobals(const Archive& a, const std::string& where) {
  if (a.format_version != kFormatVersion) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "this build writes archive format version " +
                         std::to_string(kFormatVersion) + " only, not " +
                         std::to_string(a.format_version),
                     where);
  }
  const auto finite = [](const spectral::Spectrum& s) {
    for (int i = 0; i < spectral::Spectrum::size(); ++i) {
      if (!std::isfinite(s[i])) return false;
    }
    return true;
  };
  for (size_t k = 0; k < 3; ++k) {
    if (!finite(a.basis[k])) {
      return MakeError(ErrorCode::kOutOfRange, "basis " + std::to_string(k) + " holds NaN/Inf",
                       where);
    }
  }
  if (!finite(a.capture_illuminant_spd)) {
    return MakeError(ErrorCode::kOutOfRange, "capture illuminant SPD holds NaN/Inf", where);
  }
  const SpecularLobe& s = a.specular;
  if (!std::isfinite(s.gamma_rad) || !std::isfinite(s.beta) ||
      !std::isfinite(s.refractive_index) || s.gamma_rad < 0.0 || s.beta < 0.0 ||
      s.refractive_index < 1.0 || (s.present && s.gamma_rad <= 0.0)) {
    return MakeError(ErrorCode::kOutOfRange,
                     "specular lobe needs finite gamma_rad, beta >= 0 (gamma_rad > 0 when "
                     "present) and refractive_index >= 1",
                     where);
  }
  if (!std::isfinite(a.canvas_width_mm) || !std::isfinite(a.canvas_height_mm) ||
      a.canvas_width_mm < 0.0 || a.canvas_height_mm < 0.0) {
    return MakeError(ErrorCode::kOutOfRange, "canvas size must be finite and >= 0 mm", where);
  }
  if (!a.estimator_json.empty() &&
      nlohmann::json::parse(a.estimator_json, nullptr, false).is_discarded()) {
    return MakeError(ErrorCode::kInvalidArgument, "estimator_json is not valid JSON", where);
  }
  return OkStatus();
}

}  // namespace

Status WriteArchive(const Archive& archive, const fs::path& path) {
  const std::string where = path.string();
  IMPASTO_RETURN_IF_ERROR(ValidateGlobals(archive, where));
  IMPASTO_RETURN_IF_ERROR(ValidatePixels(archive, where));

  const int w = archive.width();
  const int h = archive.height();
  std::vector<float> interleaved(static_cast<size_t>(w) * h * kNumChannels);
  const auto planes = Planes(archive);
  for (size_t c = 0; c < planes.size(); ++c) {
    const float* src = planes[c]->data();
    for (size_t i = 0; i < static_cast<size_t>(w) * h; ++i) {
      interleaved[i * kNumChannels + c] = src[i];
    }
  }

  AtomicOutput atomic(path);
  const std::string temp = atomic.temp_path().string();
  auto out = OIIO::ImageOutput::create("openexr");
  if (!out) {
    return MakeError(ErrorCode::kUnsupported, "OpenImageIO has no OpenEXR writer", where);
  }
  OIIO::ImageSpec spec(w, h, kNumChannels, OIIO::TypeDesc::FLOAT);
  spec.channelnames.assign(kChannelNames.begin(), kChannelNames.end());
  spec.alpha_channel = -1;  // Q is not an alpha: no premultiplication anywhere
  spec.attribute("compression", "zip");  // lossless
  internal::EncodeHeader(archive, spec);
  if (!out->open(temp, spec)) {
    return MakeError(ErrorCode::kIo, "cannot create: " + out->geterror(), where);
  }
  if (!out->write_image(OIIO::TypeDesc::FLOAT, interleaved.data())) {
    const std::string why = out->geterror();
    out->close();
    return MakeError(ErrorCode::kIo, "write failed: " + why, where);
  }
  if (!out->close()) {
    return MakeError(ErrorCode::kIo, "closing failed: " + out->geterror(), where);
  }
  return atomic.Commit();
}

Result<Archive> ReadArchive(const fs::path& path) {
  const std::string where = path.string();
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) {
    return MakeError(ErrorCode::kNotFound, "archive file does not exist", where);
  }
  auto in = OIIO::ImageInput::open(where);
  if (!in) {
    std::string why = OIIO::geterror();
    return MakeError(ErrorCode::kParse, "cannot open as an image (truncated or not OpenEXR): " + why,
                     where);
  }
  if (std::string(in->format_name()) != "openexr") {
    return MakeError(ErrorCode::kParse,
                     std::string("not an OpenEXR file (OpenImageIO reads it as ") +
                         in->format_name() + ")",
                     where);
  }
  const OIIO::ImageSpec spec = in->spec();
  Archive archive;
  IMPASTO_RETURN_IF_ERROR(internal::DecodeHeader(spec, path, archive));

  std::array<int, kNumChannels> index{};
  for (size_t c = 0; c < kChannelNames.size(); ++c) {
    index[c] = spec.channelindex(kChannelNames[c]);
    if (index[c] < 0) {
      return MakeError(ErrorCode::kParse, std::string("channel ") + kChannelNames[c] + " missing",
                       where + ": channels");
    }
  }
  const int w = spec.width;
  const int h = spec.height;
  const int n = spec.nchannels;
  if (w <= 0 || h <= 0) return MakeError(ErrorCode::kParse, "empty data window", where);
  std::vector<float> pixels(static_cast<size_t>(w) * h * n);
  if (!in->read_image(0, 0, 0, n, OIIO::TypeDesc::FLOAT, pixels.data())) {
    return MakeError(ErrorCode::kParse,
                     "pixel data unreadable (truncated or corrupt): " + in->geterror(), where);
  }
  in->close();
  auto planes = Planes(archive);
  for (size_t c = 0; c < planes.size(); ++c) {
    *planes[c] = imaging::ImageF(w, h, 1);
    float* dst = planes[c]->data();
    for (size_t i = 0; i < static_cast<size_t>(w) * h; ++i) {
      dst[i] = pixels[i * static_cast<size_t>(n) + static_cast<size_t>(index[c])];
    }
  }
  IMPASTO_RETURN_IF_ERROR(ValidatePixels(archive, where));
  return archive;
}

}  // namespace impasto::archive
