// Writer of the project's stack manifest (docs/manifest.md), used by the simulator.
// Images first, each atomically; manifest.json last and atomically, so a directory with a
// manifest always holds every file the manifest names.
#include <cmath>
#include <cstdio>
#include <string>
#include <system_error>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "common/atomic_file.h"
#include "imaging/image_io.h"
#include "imaging/manifest.h"
#include "imaging/stack_io.h"
#include "spectral/grid.h"

namespace impasto::imaging {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

std::string IndexedName(const std::string& folder, size_t i, size_t count, const std::string& ext) {
  const int digits = std::max(3, static_cast<int>(std::to_string(count).size()));
  return fmt::format("{}/{:0{}d}{}", folder, i + 1, digits, ext);
}

// sRGB stacks hold linear frames in memory (decoded on load); on disk they carry the
// transfer again so that the reader's decoding gives back the same light, to within the
// 16-bit quantisation of the round trip (image_io.h).
ImageU16 ForDisk(const ImageU16& linear, Encoding encoding) {
  if (encoding == Encoding::kLinear) return linear;
  ImageU16 out = linear;
  for (uint16_t& v : out.samples()) {
    v = static_cast<uint16_t>(std::lround(LinearToSrgb(v / 65535.0) * 65535.0));
  }
  return out;
}

Status WriteFrame(const ImageU16& image, const fs::path& dir, const std::string& name,
                  Encoding encoding) {
  ImageWriteOptions wo;
  wo.color = encoding == Encoding::kSrgb ? ColorTag::kSrgb : ColorTag::kLinear;
  return WriteImage(ForDisk(image, encoding), dir / name, wo);
}

// One spectrum per column on the canonical grid, the layout LoadSpectralTable reads.
Status WriteSpectraCsv(const fs::path& path, const std::vector<std::string>& names,
                       const std::vector<const spectral::Spectrum*>& spectra) {
  std::string text = "wavelength_nm";
  for (const std::string& n : names) text += "," + n;
  text += "\n";
  for (int i = 0; i < spectral::kNumSamples; ++i) {
    text += fmt::format("{}", spectral::kCanonicalGrid.WavelengthNm(i));
    for (const spectral::Spectrum* s : spectra) {
      if (!std::isfinite((*s)[i])) {
        return MakeError(ErrorCode::kOutOfRange, "spectrum holds NaN/Inf", path.string());
      }
      text += fmt::format(",{}", (*s)[i]);  // fmt's shortest round-trip form
    }
    text += "\n";
  }
  return WriteFileAtomically(path, text);
}

json Vec(const Eigen::Vector3d& v) { return json::array({v.x(), v.y(), v.z()}); }

}  // namespace

Status WriteStack(const Stack& stack, const fs::path& dir, const StackWriteOptions& options) {
  IMPASTO_RETURN_IF_ERROR(ValidateStack(stack));
  std::string ext;
  if (options.frame_format == "png") {
    ext = ".png";
  } else if (options.frame_format == "tiff" || options.frame_format == "tif") {
    ext = ".tif";
  } else {
    return MakeError(ErrorCode::kInvalidArgument,
                     "frame format must be \"png\" or \"tiff\", not \"" + options.frame_format +
                         "\"",
                     "frame_format");
  }
  for (const double v : {stack.canvas_width_mm, stack.canvas_height_mm, stack.pixel_pitch_mm,
                         stack.camera_distance_mm, stack.white_reflectance}) {
    if (!std::isfinite(v) || v < 0.0) {
      return MakeError(ErrorCode::kOutOfRange, "stack geometry must be finite and >= 0",
                       dir.string());
    }
  }
  std::error_code ec;
  fs::create_directories(dir / "frames", ec);
  if (!stack.white.empty()) fs::create_directories(dir / "white", ec);
  if (ec) return MakeError(ErrorCode::kIo, "cannot create directory: " + ec.message(), dir.string());

  json root;
  root["format"] = internal::kManifestFormat;
  root["format_version"] = internal::kManifestVersion;
  root["encoding"] = stack.encoding == Encoding::kSrgb ? "srgb" : "linear";
  root["file_format"] = options.frame_format == "png" ? "png" : "tiff";
  json frames = json::array();
  const size_t n = stack.frames.size();
  for (size_t i = 0; i < n; ++i) {
    const Frame& f = stack.frames[i];
    const std::string name = IndexedName("frames", i, n, ext);
    IMPASTO_RETURN_IF_ERROR(WriteFrame(f.image, dir, name, stack.encoding));
    json lamp = {{"name", f.lamp.name},
                 {"direction", Vec(f.lamp.direction)},
                 {"rgb_intensity", f.lamp.rgb_intensity}};
    if (f.lamp.position_mm) lamp["position_mm"] = Vec(*f.lamp.position_mm);
    frames.push_back({{"file", name}, {"lamp", lamp}});
  }
  root["frames"] = frames;
  json white = json::array();
  for (size_t i = 0; i < stack.white.size(); ++i) {
    const std::string name = IndexedName("white", i, n, ext);
    IMPASTO_RETURN_IF_ERROR(WriteFrame(stack.white[i], dir, name, stack.encoding));
    white.push_back(name);
  }
  root["white"] = white;
  if (stack.dark) {
    const std::string name = "dark" + ext;
    IMPASTO_RETURN_IF_ERROR(WriteFrame(*stack.dark, dir, name, stack.encoding));
    root["dark"] = name;
  }
  if (stack.mask) {
    IMPASTO_RETURN_IF_ERROR(WriteImage(*stack.mask, dir / "mask.png"));
    root["mask"] = "mask.png";
  }
  root["black_level"] = stack.black_level;
  root["white_level"] = stack.white_level;
  root["bit_depth"] = stack.bit_depth;
  root["white_reflectance"] = stack.white_reflectance;

  if (!options.camera_name.empty()) {
    root["camera"] = {{"name", options.camera_name}};
  } else if (stack.camera) {
    const auto& rgb = stack.camera->rgb;
    IMPASTO_RETURN_IF_ERROR(
        WriteSpectraCsv(dir / "camera.csv", {"r", "g", "b"}, {&rgb[0], &rgb[1], &rgb[2]}));
    root["camera"] = {{"name", stack.camera->name}, {"file", "camera.csv"}};
  }
  const std::string illuminant_name =
      options.illuminant_name.empty() ? stack.illuminant_name : options.illuminant_name;
  if (!options.illuminant_name.empty() || (!stack.illuminant && !stack.illuminant_name.empty())) {
    root["illuminant"] = {{"name", illuminant_name}};
  } else if (stack.illuminant) {
    const std::string name = illuminant_name.empty() ? "lamp" : illuminant_name;
    IMPASTO_RETURN_IF_ERROR(WriteSpectraCsv(dir / "illuminant.csv", {"spd"}, {&*stack.illuminant}));
    root["illuminant"] = {{"name", name}, {"spd_file", "illuminant.csv"}};
  }
  root["canvas_width_mm"] = stack.canvas_width_mm;
  root["canvas_height_mm"] = stack.canvas_height_mm;
  root["pixel_pitch_mm"] = stack.pixel_pitch_mm;
  root["camera_distance_mm"] = stack.camera_distance_mm;
  return WriteFileAtomically(dir / internal::kManifestName, root.dump(2) + "\n");
}

}  // namespace impasto::imaging
