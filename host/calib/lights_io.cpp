// Reading lamp frames from a directory and the light file (lights.json).
#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "calib/lights.h"
#include "common/atomic_file.h"
#include "imaging/image_io.h"
#include "imaging/stack_io.h"

namespace impasto::calib {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

bool IsImageFile(const fs::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  return ext == ".png" || ext == ".tif" || ext == ".tiff" || ext == ".jpg" || ext == ".jpeg" ||
         ext == ".exr";
}

json Vec(const Eigen::Vector3d& v) { return json::array({v.x(), v.y(), v.z()}); }
json Vec(const Eigen::Vector2d& v) { return json::array({v.x(), v.y()}); }

Result<Eigen::Vector3d> ReadVec3(const json& j, const std::string& where) {
  if (!j.is_array() || j.size() != 3 || !j[0].is_number() || !j[1].is_number() ||
      !j[2].is_number()) {
    return MakeError(ErrorCode::kParse, "expected an array of 3 numbers", where);
  }
  Eigen::Vector3d v(j[0].get<double>(), j[1].get<double>(), j[2].get<double>());
  if (!v.allFinite()) return MakeError(ErrorCode::kParse, "non-finite value", where);
  return v;
}

}  // namespace

Result<std::vector<LightFrame>> ReadLightFrames(const fs::path& dir, double white_level,
                                                CameraModel* camera) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) {
    return MakeError(ErrorCode::kNotFound, "not a directory", dir.string());
  }
  if (!(white_level > 0.0) || !std::isfinite(white_level)) {
    return MakeError(ErrorCode::kInvalidArgument, "white level must be positive", "--white-level");
  }
  if (fs::exists(dir / "manifest.json", ec)) {
    imaging::StackReadOptions ro;
    ro.load_white = false;
    ro.load_dark = false;
    IMPASTO_ASSIGN_OR_RETURN(imaging::Stack stack, imaging::ReadManifestStack(dir, ro));
    std::vector<LightFrame> frames;
    for (const imaging::Frame& fr : stack.frames) {
      LightFrame f;
      f.file = fr.file;
      f.lamp = fr.lamp.name.empty() ? fs::path(fr.file).stem().string() : fr.lamp.name;
      f.luminance = Luminance(fr.image, stack.white_level);
      f.clip_luminance = ClipLuminance(fr.image, stack.white_level);
      frames.push_back(std::move(f));
    }
    if (camera->width_px == 0) camera->width_px = stack.width(), camera->height_px = stack.height();
    if (camera->pixel_pitch_mm <= 0.0) camera->pixel_pitch_mm = stack.pixel_pitch_mm;
    if (camera->camera_distance_mm <= 0.0) camera->camera_distance_mm = stack.camera_distance_mm;
    return frames;
  }
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    if (e.is_regular_file() && IsImageFile(e.path()) && e.path().stem().string().rfind("dark", 0) != 0) {
      files.push_back(e.path());
    }
  }
  std::sort(files.begin(), files.end());
  if (files.empty()) {
    return MakeError(ErrorCode::kNotFound, "no lamp frames (png, tif, jpg, exr) in the directory",
                     dir.string());
  }
  std::vector<LightFrame> frames;
  for (const fs::path& p : files) {
    imaging::ImageReadOptions ro;
    std::string ext = p.extension().string();
    ro.srgb_decode = (ext == ".jpg" || ext == ".jpeg" || ext == ".JPG" || ext == ".JPEG");
    IMPASTO_ASSIGN_OR_RETURN(auto img, imaging::ReadImageU16(p, ro));
    const std::string stem = p.stem().string();
    LightFrame f;
    f.file = p.filename().string();
    const size_t at = stem.find('@');
    f.lamp = stem.substr(0, at);
    f.placement = at == std::string::npos ? "" : stem.substr(at + 1);
    f.luminance = Luminance(img, white_level);
    f.clip_luminance = ClipLuminance(img, white_level);
    if (camera->width_px == 0) {
      camera->width_px = img.width();
      camera->height_px = img.height();
    }
    frames.push_back(std::move(f));
  }
  return frames;
}

Status WriteLightsJson(const LightCalibration& cal, const fs::path& path) {
  json j;
  j["format"] = "impasto-lights";
  j["format_version"] = 1;
  j["frame"] = "canvas: origin at the canvas centre, x right, y up, z toward the camera, mm";
  j["camera"] = {{"width_px", cal.camera.width_px},
                 {"height_px", cal.camera.height_px},
                 {"pixel_pitch_mm", cal.camera.pixel_pitch_mm},
                 {"camera_distance_mm", cal.camera.camera_distance_mm},
                 {"cx_px", cal.camera.cx()},
                 {"cy_px", cal.camera.cy()}};
  j["sphere_diameter_mm"] = cal.sphere_diameter_mm;
  json lamps = json::array();
  for (const LampCalibration& l : cal.lamps) {
    json jl;
    jl["name"] = l.name;
    jl["direction"] = Vec(l.direction);
    jl["position_mm"] = l.position_mm ? Vec(*l.position_mm) : json(nullptr);
    jl["rms_residual_mm"] = l.rms_residual_mm;
    jl["max_residual_mm"] = l.max_residual_mm;
    jl["direction_spread_deg"] = l.direction_spread_deg;
    if (!l.note.empty()) jl["note"] = l.note;
    json samples = json::array();
    for (const SphereSample& s : l.samples) {
      samples.push_back({{"frame", s.frame},
                         {"sphere", s.sphere_index + 1},
                         {"outline_centre_px", Vec(s.outline.centre_px)},
                         {"outline_radius_px", s.outline.radius_px()},
                         {"outline_fit_rms_px", s.outline.fit_rms_px},
                         {"highlight_px", Vec(s.highlight_px)},
                         {"highlight_method", s.highlight_fitted ? "skirt fit" : "centroid"},
                         {"sphere_centre_mm", Vec(s.centre_mm)},
                         {"highlight_point_mm", Vec(s.surface_mm)},
                         {"direction", Vec(s.direction)}});
    }
    jl["spheres"] = std::move(samples);
    lamps.push_back(std::move(jl));
  }
  j["lamps"] = std::move(lamps);
  return WriteFileAtomically(path, j.dump(2) + "\n");
}

static Result<LightCalibration> ReadLightsJsonImpl(const fs::path& path) {
  std::ifstream in(path);
  if (!in) return MakeError(ErrorCode::kNotFound, "cannot open the light file", path.string());
  std::stringstream ss;
  ss << in.rdbuf();
  json j = json::parse(ss.str(), nullptr, /*allow_exceptions=*/false);
  const std::string where = path.string();
  if (j.is_discarded() || !j.is_object()) {
    return MakeError(ErrorCode::kParse, "not valid JSON", where);
  }
  if (j.value("format", "") != "impasto-lights") {
    return MakeError(ErrorCode::kParse, "not an impasto light file (field \"format\")", where);
  }
  if (j.value("format_version", 0) != 1) {
    return MakeError(ErrorCode::kUnsupported, "unsupported format_version (this build reads 1)",
                     where + ": format_version");
  }
  LightCalibration cal;
  const json& c = j.value("camera", json::object());
  cal.camera.width_px = c.value("width_px", 0);
  cal.camera.height_px = c.value("height_px", 0);
  cal.camera.pixel_pitch_mm = c.value("pixel_pitch_mm", 0.0);
  cal.camera.camera_distance_mm = c.value("camera_distance_mm", 0.0);
  cal.camera.cx_px = c.value("cx_px", -1.0);
  cal.camera.cy_px = c.value("cy_px", -1.0);
  cal.sphere_diameter_mm = j.value("sphere_diameter_mm", 0.0);
  if (!j.contains("lamps") || !j["lamps"].is_array() || j["lamps"].empty()) {
    return MakeError(ErrorCode::kParse, "no lamps", where + ": lamps");
  }
  for (size_t i = 0; i < j["lamps"].size(); ++i) {
    const json& jl = j["lamps"][i];
    const std::string w = where + ": lamps[" + std::to_string(i) + "]";
    LampCalibration l;
    l.name = jl.value("name", "");
    if (l.name.empty()) return MakeError(ErrorCode::kParse, "lamp without a name", w);
    IMPASTO_ASSIGN_OR_RETURN(l.direction, ReadVec3(jl.value("direction", json()), w + ".direction"));
    if (std::abs(l.direction.norm() - 1.0) > 1e-6) {
      return MakeError(ErrorCode::kParse, "direction is not a unit vector", w + ".direction");
    }
    if (jl.contains("position_mm") && !jl["position_mm"].is_null()) {
      IMPASTO_ASSIGN_OR_RETURN(auto p, ReadVec3(jl["position_mm"], w + ".position_mm"));
      l.position_mm = p;
    }
    l.rms_residual_mm = jl.value("rms_residual_mm", 0.0);
    l.max_residual_mm = jl.value("max_residual_mm", 0.0);
    l.direction_spread_deg = jl.value("direction_spread_deg", 0.0);
    l.note = jl.value("note", "");
    cal.lamps.push_back(std::move(l));
  }
  return cal;
}

Result<LightCalibration> ReadLightsJson(const fs::path& path) {
  try {  // wrong JSON types throw inside nlohmann's accessors: bad input, reported as such
    return ReadLightsJsonImpl(path);
  } catch (const nlohmann::json::exception& e) {
    return MakeError(ErrorCode::kParse, std::string("malformed light file: ") + e.what(), path.string());
  }
}

}  // namespace impasto::calib
