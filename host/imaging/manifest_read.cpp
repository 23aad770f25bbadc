// Reader of the project's stack manifest (docs/manifest.md).  Every error names the manifest
// and the JSON field ("…/manifest.json: frames[3].lamp.direction") or the file it refers to.
#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <sstream>
#include <system_error>

#include <nlohmann/json.hpp>

#include "imaging/image_io.h"
#include "imaging/manifest.h"
#include "imaging/stack_internal.h"
#include "imaging/stack_io.h"
#include "spectral/library.h"

namespace impasto::imaging {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

// Lamp directions are written with round-trip precision; 1e-6 allows a hand-edited file
// with 7 significant digits.
constexpr double kDirectionTolerance = 1e-6;

class Reader {
 public:
  Reader(const json& root, fs::path manifest) : root_(root), manifest_(std::move(manifest)) {}

  Error Bad(const std::string& field, const std::string& message,
            ErrorCode code = ErrorCode::kParse) const {
    return MakeError(code, message, manifest_.string() + ": " + field);
  }

  // Optional finite number; absent or null gives `fallback`.
  Result<double> Number(const json& obj, const std::string& key, const std::string& field,
                        double fallback) const {
    if (!obj.contains(key) || obj[key].is_null()) return fallback;
    const json& v = obj[key];
    if (!v.is_number()) return Bad(field, "must be a number");
    const double d = v.get<double>();
    if (!std::isfinite(d)) return Bad(field, "must be finite (NaN/Inf found)");
    return d;
  }

  Result<Eigen::Vector3d> Vector(const json& v, const std::string& field) const {
    if (!v.is_array() || v.size() != 3) return Bad(field, "must be an array of 3 numbers");
    Eigen::Vector3d out;
    for (int i = 0; i < 3; ++i) {
      const json& e = v[static_cast<size_t>(i)];
      if (!e.is_number() || !std::isfinite(e.get<double>())) {
        return Bad(field + "[" + std::to_string(i) + "]", "must be a finite number");
      }
      out[i] = e.get<double>();
    }
    return out;
  }

  Result<std::string> String(const json& obj, const std::string& key,
                             const std::string& field) const {
    if (!obj.contains(key) || !obj[key].is_string() || obj[key].get<std::string>().empty()) {
      return Bad(field, "must be a non-empty string");
    }
    return obj[key].get<std::string>();
  }

  Result<Lamp> ReadLamp(const json& j, const std::string& field) const {
    if (!j.is_object()) return Bad(field, "must be an object");
    Lamp lamp;
    if (j.contains("name")) {
      if (!j["name"].is_string()) return Bad(field + ".name", "must be a string");
      lamp.name = j["name"].get<std::string>();
    }
    if (!j.contains("direction")) return Bad(field + ".direction", "missing");
    IMPASTO_ASSIGN_OR_RETURN(const Eigen::Vector3d d, Vector(j["direction"], field + ".direction"));
    IMPASTO_ASSIGN_OR_RETURN(lamp.direction,
                             internal::UnitDirection({d.x(), d.y(), d.z()}, kDirectionTolerance,
                                                     manifest_.string() + ": " + field +
                                                         ".direction"));
    if (j.contains("position_mm") && !j["position_mm"].is_null()) {
      IMPASTO_ASSIGN_OR_RETURN(lamp.position_mm, Vector(j["position_mm"], field + ".position_mm"));
    }
    if (j.contains("rgb_intensity")) {
      IMPASTO_ASSIGN_OR_RETURN(const Eigen::Vector3d s,
                               Vector(j["rgb_intensity"], field + ".rgb_intensity"));
      if ((s.array() <= 0.0).any()) return Bad(field + ".rgb_intensity", "must be > 0");
      lamp.rgb_intensity = {s.x(), s.y(), s.z()};
    }
    return lamp;
  }

  Result<ImageU16> Image(const std::string& file, const std::string& field, bool srgb) const {
    const fs::path p = manifest_.parent_path() / file;
    std::error_code ec;
    if (!fs::exists(p, ec)) {
      return MakeError(ErrorCode::kNotFound, "file named by " + field + " does not exist",
                       p.string());
    }
    ImageReadOptions ro;
    ro.srgb_decode = srgb;
    return ReadImageU16(p, ro);
  }

  fs::path Resolve(const std::string& file) const { return manifest_.parent_path() / file; }

 private:
  const json& root_;
  fs::path manifest_;
};

}  // namespace

Result<Stack> ReadManifestStack(const fs::path& path, const StackReadOptions& options) {
  std::error_code ec;
  const fs::path manifest = fs::is_directory(path, ec) ? path / internal::kManifestName : path;
  std::ifstream f(manifest);
  if (!f) return MakeError(ErrorCode::kNotFound, "cannot open manifest", manifest.string());
  std::stringstream text;
  text << f.rdbuf();
  if (text.str().find_first_not_of(" \t\r\n") == std::string::npos) {
    return MakeError(ErrorCode::kParse, "manifest is empty", manifest.string());
  }
  json root;
  try {
    root = json::parse(text.str());
  } catch (const json::parse_error& e) {
    // nlohmann reports a byte offset; turn it into the line an editor shows.
    const std::string& t = text.str();
    const size_t end = std::min(static_cast<size_t>(e.byte), t.size());
    const auto line = 1 + std::count(t.begin(), t.begin() + static_cast<std::ptrdiff_t>(end), '\n');
    return MakeError(ErrorCode::kParse, std::string("invalid JSON (NaN/Inf are not JSON): ") + e.what(),
                     manifest.string() + ":" + std::to_string(line));
  } catch (const json::exception& e) {  // e.g. out_of_range.406: a number overflowing double
    return MakeError(ErrorCode::kParse, std::string("invalid JSON: ") + e.what(),
                     manifest.string());
  }
  if (!root.is_object()) {
    return MakeError(ErrorCode::kParse, "not a JSON object", manifest.string());
  }
  const Reader r(root, manifest);
  if (!root.contains("format_version") || !root["format_version"].is_number_integer()) {
    return r.Bad("format_version", "missing or not an integer");
  }
  const int version = root["format_version"].get<int>();
  if (version != internal::kManifestVersion) {
    return r.Bad("format_version",
                 "unknown manifest version " + std::to_string(version) + " (this build reads " +
                     std::to_string(internal::kManifestVersion) + ")",
                 ErrorCode::kUnsupported);
  }
  if (!root.contains("frames") || !root["frames"].is_array() || root["frames"].empty()) {
    return r.Bad("frames", "manifest lists no frames");
  }
  const json& frames = root["frames"];
  const int n = static_cast<int>(frames.size());
  IMPASTO_ASSIGN_OR_RETURN(const std::vector<int> picked,
                           internal::SelectLamps(options.lights, n, manifest.string() + ": frames"));

  Stack stack;
  stack.source = manifest.parent_path().string();
  stack.format = "impasto-manifest";
  std::string encoding = "linear";
  if (root.contains("encoding")) {
    if (!root["encoding"].is_string()) return r.Bad("encoding", "must be \"linear\" or \"srgb\"");
    encoding = root["encoding"].get<std::string>();
  }
  if (encoding != "linear" && encoding != "srgb") {
    return r.Bad("encoding", "must be \"linear\" or \"srgb\", not \"" + encoding + "\"");
  }
  stack.encoding = encoding == "srgb" ? Encoding::kSrgb : Encoding::kLinear;
  const bool srgb = stack.encoding == Encoding::kSrgb;
  if (root.contains("file_format") && root["file_format"].is_string()) {
    stack.file_format = root["file_format"].get<std::string>();
  }
  IMPASTO_ASSIGN_OR_RETURN(stack.black_level, r.Number(root, "black_level", "black_level", 0.0));
  IMPASTO_ASSIGN_OR_RETURN(stack.white_level,
                           r.Number(root, "white_level", "white_level", 65535.0));
  IMPASTO_ASSIGN_OR_RETURN(const double bits, r.Number(root, "bit_depth", "bit_depth", 16));
  if (bits < 1 || bits > 16 || bits != std::floor(bits)) {
    return r.Bad("bit_depth", "must be an integer in 1..16", ErrorCode::kOutOfRange);
  }
  stack.bit_depth = static_cast<int>(bits);
  IMPASTO_ASSIGN_OR_RETURN(stack.white_reflectance,
                           r.Number(root, "white_reflectance", "white_reflectance", 1.0));
  if (stack.white_reflectance <= 0.0 || stack.white_reflectance > 1.5) {
    return r.Bad("white_reflectance", "must be in (0, 1.5]", ErrorCode::kOutOfRange);
  }
  const std::pair<const char*, double*> geometry[] = {
      {"canvas_width_mm", &stack.canvas_width_mm},
      {"canvas_height_mm", &stack.canvas_height_mm},
      {"pixel_pitch_mm", &stack.pixel_pitch_mm},
      {"camera_distance_mm", &stack.camera_distance_mm}};
  for (const auto& [key, dst] : geometry) {
    IMPASTO_ASSIGN_OR_RETURN(*dst, r.Number(root, key, key, 0.0));
    if (*dst < 0.0) return r.Bad(key, "must be >= 0", ErrorCode::kOutOfRange);
  }

  // A lamp's name is how its frame, its white board and its calibration are matched: two
  // different lamps (directions or positions differ) under one name would silently pair one
  // with the other's data.  Several frames of one lamp (an exposure series) keep its name.
  std::map<std::string, std::pair<int, Lamp>> lamp_of_name;
  for (const int i : picked) {
    const std::string field = "frames[" + std::to_string(i) + "]";
    const json& fj = frames[static_cast<size_t>(i)];
    if (!fj.is_object()) return r.Bad(field, "must be an object");
    Frame frame;
    IMPASTO_ASSIGN_OR_RETURN(frame.file, r.String(fj, "file", field + ".file"));
    if (!fj.contains("lamp")) return r.Bad(field + ".lamp", "missing");
    IMPASTO_ASSIGN_OR_RETURN(frame.lamp, r.ReadLamp(fj["lamp"], field + ".lamp"));
    if (!frame.lamp.name.empty()) {
      const auto [it, fresh] = lamp_of_name.emplace(frame.lamp.name, std::make_pair(i, frame.lamp));
      const Lamp& seen = it->second.second;
      const bool same_lamp = seen.direction.isApprox(frame.lamp.direction, 1e-9) &&
                             seen.position_mm.has_value() == frame.lamp.position_mm.has_value() &&
                             (!seen.position_mm || seen.position_mm->isApprox(*frame.lamp.position_mm, 1e-9));
      if (!fresh && !same_lamp) {
        return r.Bad(field + ".lamp.name",
                     "\"" + frame.lamp.name + "\" is already the name of frames[" +
                         std::to_string(it->second.first) +
                         "]'s lamp, which has another direction or position: each lamp needs its own name");
      }
    }
    IMPASTO_ASSIGN_OR_RETURN(frame.image, r.Image(frame.file, field + ".file", srgb));
    stack.frames.push_back(std::move(frame));
  }

  if (root.contains("white") && !root["white"].is_null()) {
    const json& white = root["white"];
    if (!white.is_array()) return r.Bad("white", "must be an array of file names");
    if (!white.empty() && static_cast<int>(white.size()) != n) {
      return r.Bad("white",
                   std::to_string(white.size()) + " white frames for " + std::to_string(n) +
                       " frames (need one per frame, same order)",
                   ErrorCode::kInvalidArgument);
    }
    if (options.load_white && !white.empty()) {
      for (const int i : picked) {
        const std::string field = "white[" + std::to_string(i) + "]";
        const json& w = white[static_cast<size_t>(i)];
        if (!w.is_string() || w.get<std::string>().empty()) return r.Bad(field, "must be a file name");
        IMPASTO_ASSIGN_OR_RETURN(ImageU16 img, r.Image(w.get<std::string>(), field, srgb));
        stack.white.push_back(std::move(img));
      }
    }
  }
  if (root.contains("dark") && !root["dark"].is_null()) {
    if (!root["dark"].is_string()) return r.Bad("dark", "must be a file name");
    if (options.load_dark) {
      IMPASTO_ASSIGN_OR_RETURN(stack.dark, r.Image(root["dark"].get<std::string>(), "dark", srgb));
    }
  }
  if (root.contains("mask") && !root["mask"].is_null()) {
    if (!root["mask"].is_string()) return r.Bad("mask", "must be a file name");
    IMPASTO_ASSIGN_OR_RETURN(ImageU16 m, r.Image(root["mask"].get<std::string>(), "mask", false));
    if (m.channels() != 1) return r.Bad("mask", "mask image must have one channel");
    stack.mask = std::move(m);
  }

  if (root.contains("camera") && !root["camera"].is_null()) {
    const json& c = root["camera"];
    if (!c.is_object()) return r.Bad("camera", "must be an object {name} or {name, file}");
    const bool has_file = c.contains("file") && c["file"].is_string();
    const bool has_name = c.contains("name") && c["name"].is_string();
    if (!has_file && !has_name) return r.Bad("camera", "needs \"name\" or \"file\"");
    const std::string what = has_file ? r.Resolve(c["file"].get<std::string>()).string()
                                      : c["name"].get<std::string>();
    auto cam = spectral::LoadCamera(what);
    if (!cam.ok()) return r.Bad("camera", cam.error().ToString(), cam.error().code);
    if (has_name) cam->name = c["name"].get<std::string>();
    stack.camera = std::move(cam).value();
  }
  if (root.contains("illuminant") && !root["illuminant"].is_null()) {
    const json& il = root["illuminant"];
    if (!il.is_object()) return r.Bad("illuminant", "must be an object {name} or {name, spd_file}");
    const bool has_file = il.contains("spd_file") && il["spd_file"].is_string();
    IMPASTO_ASSIGN_OR_RETURN(stack.illuminant_name, r.String(il, "name", "illuminant.name"));
    const std::string what =
        has_file ? r.Resolve(il["spd_file"].get<std::string>()).string() : stack.illuminant_name;
    auto spd = spectral::LoadIlluminant(what);
    if (!spd.ok()) return r.Bad("illuminant", spd.error().ToString(), spd.error().code);
    stack.illuminant = std::move(spd).value();
  }
  // Frame errors name the frame file; say which manifest it belongs to as well.
  IMPASTO_RETURN_IF_ERROR(internal::ValidateWithSource(stack, manifest.string()));
  return stack;
}

}  // namespace impasto::imaging
