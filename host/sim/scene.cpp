#include "sim/scene.h"

#include <array>
#include <cmath>
#include <fstream>
#include <numbers>
#include <set>
#include <sstream>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "common/paths.h"

namespace impasto::sim {
namespace {

using nlohmann::json;

constexpr double kDegToRad = std::numbers::pi / 180.0;

Error FieldError(std::string_view where, const std::string& field, const std::string& what) {
  return MakeError(ErrorCode::kParse, "field '" + field + "': " + what, std::string(where));
}

// Reads `obj[key]` into *out when present; the type must match.  Each getter also records
// the key as known so that unknown keys (typos) can be reported.
class Reader {
 public:
  Reader(const json& obj, std::string_view where, std::string prefix)
      : obj_(obj), where_(where), prefix_(std::move(prefix)) {}

  template <typename T>
  Status Get(const char* key, T* out) {
    known_.insert(key);
    auto it = obj_.find(key);
    if (it == obj_.end()) return OkStatus();
    try {
      *out = it->template get<T>();
    } catch (const json::exception& e) {
      return FieldError(where_, prefix_ + key, std::string("wrong type: ") + e.what());
    }
    return OkStatus();
  }
  Status GetPositive(const char* key, double* out) {
    IMPASTO_RETURN_IF_ERROR(Get(key, out));
    if (!(std::isfinite(*out) && *out > 0.0)) {
      return FieldError(where_, prefix_ + key, "must be a positive finite number");
    }
    return OkStatus();
  }
  template <typename T>
  Status GetInRange(const char* key, T lo, T hi, T* out) {  // a number in [lo, hi]
    IMPASTO_RETURN_IF_ERROR(Get(key, out));
    if (*out >= lo && *out <= hi) return OkStatus();
    return FieldError(where_, prefix_ + key, fmt::format("must be in {}..{}", lo, hi));
  }
  const json* Child(const char* key) {
    known_.insert(key);
    auto it = obj_.find(key);
    return it == obj_.end() ? nullptr : &*it;
  }
  Status CheckUnknown() const {
    for (auto it = obj_.begin(); it != obj_.end(); ++it) {
      if (!known_.count(it.key())) {
        return FieldError(where_, prefix_ + it.key(), "unknown key (see docs/simulator.md)");
      }
    }
    return OkStatus();
  }

 private:
  const json& obj_;
  std::string_view where_;
  std::string prefix_;
  std::set<std::string> known_;
};

Result<json> ParseJson(std::string_view text, std::string_view where) {
  try {
    return json::parse(text);
  } catch (const json::parse_error& e) {
    return MakeError(ErrorCode::kParse, std::string("invalid JSON: ") + e.what(),
                     std::string(where));
  }
}

Result<std::string> ReadText(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return MakeError(ErrorCode::kNotFound, "cannot open file", path.string());
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// "distance_mm": a number, or null / "infinity" for a lamp at infinity.
Status ReadDistance(const json& j, std::string_view where, const std::string& field,
                    std::optional<double>* out) {
  if (j.is_null() || (j.is_string() && j.get<std::string>() == "infinity")) {
    out->reset();
    return OkStatus();
  }
  if (!j.is_number() || !(j.get<double>() > 0.0) || !std::isfinite(j.get<double>())) {
    return FieldError(where, field, "must be a positive number of mm, null or \"infinity\"");
  }
  *out = j.get<double>();
  return OkStatus();
}

Status ParseLamps(const json& lamps, std::string_view where, std::optional<double> distance,
                  Rig* rig) {
  if (!lamps.is_array() || lamps.empty()) {
    return FieldError(where, "lamps", "must be a non-empty array");
  }
  for (size_t i = 0; i < lamps.size(); ++i) {
    const std::string prefix = "lamps[" + std::to_string(i) + "].";
    if (!lamps[i].is_object()) return FieldError(where, prefix, "must be an object");
    Reader r(lamps[i], where, prefix);
    LampSpec lamp;
    lamp.distance_mm = distance;
    lamp.name = "L" + std::to_string(i);
    IMPASTO_RETURN_IF_ERROR(r.Get("name", &lamp.name));
    IMPASTO_RETURN_IF_ERROR(r.Get("azimuth_deg", &lamp.azimuth_deg));
    IMPASTO_RETURN_IF_ERROR(r.Get("incidence_deg", &lamp.incidence_deg));
    IMPASTO_RETURN_IF_ERROR(r.GetPositive("intensity", &lamp.intensity));
    if (lamp.incidence_deg < 0.0 || lamp.incidence_deg >= 90.0) {
      return FieldError(where, prefix + "incidence_deg", "must be in [0, 90)");
    }
    if (const json* d = r.Child("distance_mm")) {
      IMPASTO_RETURN_IF_ERROR(ReadDistance(*d, where, prefix + "distance_mm", &lamp.distance_mm));
    }
    if (const json* p = r.Child("position_mm")) {
      if (!p->is_array() || p->size() != 3 || !(*p)[0].is_number() || !(*p)[1].is_number() ||
          !(*p)[2].is_number() || !((*p)[2].get<double>() > 0.0)) {
        return FieldError(where, prefix + "position_mm", "must be [x, y, z] in mm with z > 0");
      }
      lamp.position_mm = Eigen::Vector3d((*p)[0].get<double>(), (*p)[1].get<double>(),
                                         (*p)[2].get<double>());
    }
    IMPASTO_RETURN_IF_ERROR(r.CheckUnknown());
    rig->lamps.push_back(lamp);
  }
  return OkStatus();
}

Status ParseRigObject(const json& j, std::string_view where, Rig* rig) {
  if (!j.is_object()) return FieldError(where, "rig", "must be a JSON object");
  Reader r(j, where, "");
  IMPASTO_RETURN_IF_ERROR(r.Get("name", &rig->name));
  std::string description;
  IMPASTO_RETURN_IF_ERROR(r.Get("description", &description));
  std::optional<double> distance;
  if (const json* d = r.Child("distance_mm")) {
    IMPASTO_RETURN_IF_ERROR(ReadDistance(*d, where, "distance_mm", &distance));
  }
  const json* lamps = r.Child("lamps");
  if (!lamps) return FieldError(where, "lamps", "missing");
  IMPASTO_RETURN_IF_ERROR(ParseLamps(*lamps, where, distance, rig));
  return r.CheckUnknown();
}

Status ParseSensor(const json& j, std::string_view where, SensorConfig* s) {
  if (!j.is_object()) return FieldError(where, "sensor", "must be an object");
  Reader r(j, where, "sensor.");
  std::string preset;
  IMPASTO_RETURN_IF_ERROR(r.Get("noise", &preset));
  if (!preset.empty()) IMPASTO_RETURN_IF_ERROR(ApplyNoisePreset(preset, s));
  IMPASTO_RETURN_IF_ERROR(r.Get("bits", &s->bits));
  if (s->bits != 12 && s->bits != 14 && s->bits != 16) {
    return FieldError(where, "sensor.bits", "must be 12, 14 or 16");
  }
  IMPASTO_RETURN_IF_ERROR(r.GetPositive("full_well_e", &s->full_well_e));
  IMPASTO_RETURN_IF_ERROR(r.Get("read_noise_e", &s->read_noise_e));
  IMPASTO_RETURN_IF_ERROR(r.Get("shot_noise", &s->shot_noise));
  IMPASTO_RETURN_IF_ERROR(r.Get("black_level_dn", &s->black_level_dn));
  IMPASTO_RETURN_IF_ERROR(r.GetPositive("exposure_fraction", &s->exposure_fraction));
  IMPASTO_RETURN_IF_ERROR(r.GetPositive("knee_fraction", &s->knee_fraction));
  if (s->read_noise_e < 0.0) return FieldError(where, "sensor.read_noise_e", "must be >= 0");
  if (s->knee_fraction > 1.0) return FieldError(where, "sensor.knee_fraction", "must be <= 1");
  return r.CheckUnknown();
}

}  // namespace

const char* SceneKindName(SceneKind kind) {
  switch (kind) {
    case SceneKind::kPainting: return "default";
    case SceneKind::kSphere: return "sphere";
    case SceneKind::kWhite: return "white";
    case SceneKind::kLinearity: return "linearity";
  }
  return "?";
}

Status ApplyNoisePreset(std::string_view preset, SensorConfig* s) {
  if (preset == "none") {
    s->shot_noise = false;
    s->read_noise_e = 0.0;
  } else if (preset == "low") {
    s->shot_noise = true;
    s->read_noise_e = 2.0;
  } else if (preset == "realistic") {
    s->shot_noise = true;
    s->full_well_e = 45000.0;
    s->read_noise_e = 8.0;
  } else if (preset == "high") {
    s->shot_noise = true;
    s->full_well_e = 6000.0;
    s->read_noise_e = 3.0;
  } else {
    return MakeError(ErrorCode::kInvalidArgument,
                     "unknown noise preset '" + std::string(preset) +
                         "' (none, low, realistic, high)",
                     "noise");
  }
  return OkStatus();
}

Status ApplySceneJson(std::string_view json_text, std::string_view where, SceneConfig* c) {
  IMPASTO_ASSIGN_OR_RETURN(json j, ParseJson(json_text, where));
  if (!j.is_object()) return FieldError(where, "", "a scene file is a JSON object");
  Reader r(j, where, "");
  std::string kind;
  IMPASTO_RETURN_IF_ERROR(r.Get("scene", &kind));
  if (kind == "default" || kind == "painting") c->kind = SceneKind::kPainting;
  else if (kind == "sphere") c->kind = SceneKind::kSphere;
  else if (kind == "white") c->kind = SceneKind::kWhite;
  else if (kind == "linearity") c->kind = SceneKind::kLinearity;
  else if (!kind.empty()) return FieldError(where, "scene", "default|sphere|white|linearity");
  IMPASTO_RETURN_IF_ERROR(r.Get("width", &c->width));
  IMPASTO_RETURN_IF_ERROR(r.Get("height", &c->height));
  if (c->width < 8 || c->height < 8 || c->width > 20000 || c->height > 20000) {
    return FieldError(where, "width/height", "must be in 8..20000 pixels");
  }
  IMPASTO_RETURN_IF_ERROR(r.GetPositive("pixel_pitch_mm", &c->pixel_pitch_mm));
  IMPASTO_RETURN_IF_ERROR(r.Get("seed", &c->seed));
  IMPASTO_RETURN_IF_ERROR(r.Get("palette", &c->palette));
  IMPASTO_RETURN_IF_ERROR(r.Get("basis", &c->basis));
  IMPASTO_RETURN_IF_ERROR(r.Get("lamps_at_infinity", &c->lamps_at_infinity));
  if (const json* d = r.Child("lamp_distance_mm")) {
    std::optional<double> dist;
    IMPASTO_RETURN_IF_ERROR(ReadDistance(*d, where, "lamp_distance_mm", &dist));
    if (dist) c->lamp_distance_mm = dist;
    else c->lamps_at_infinity = true;
  }
  IMPASTO_RETURN_IF_ERROR(r.Get("illuminant", &c->illuminant));
  IMPASTO_RETURN_IF_ERROR(r.Get("camera", &c->camera));
  IMPASTO_RETURN_IF_ERROR(r.Get("camera_distance_mm", &c->camera_distance_mm));
  if (c->camera_distance_mm < 0.0) return FieldError(where, "camera_distance_mm", "must be >= 0");
  IMPASTO_RETURN_IF_ERROR(r.GetPositive("gamma_rad", &c->gamma_rad));
  IMPASTO_RETURN_IF_ERROR(r.Get("beta", &c->beta));
  if (!(c->beta >= 0.0)) return FieldError(where, "beta", "must be >= 0");
  IMPASTO_RETURN_IF_ERROR(r.GetPositive("refractive_index", &c->refractive_index));
  IMPASTO_RETURN_IF_ERROR(r.GetPositive("white_reflectance", &c->white_reflectance));
  IMPASTO_RETURN_IF_ERROR(r.Get("ambient_level", &c->ambient_level));
  if (!(c->ambient_level >= 0.0)) return FieldError(where, "ambient_level", "must be >= 0");
  IMPASTO_RETURN_IF_ERROR(r.Get("ambient_illuminant", &c->ambient_illuminant));
  IMPASTO_RETURN_IF_ERROR(r.Get("noise", &c->noise));
  if (r.Child("noise") && !c->noise.empty()) {
    IMPASTO_RETURN_IF_ERROR(ApplyNoisePreset(c->noise, &c->sensor));
  }
  if (const json* s = r.Child("sensor")) IMPASTO_RETURN_IF_ERROR(ParseSensor(*s, where, &c->sensor));
  IMPASTO_RETURN_IF_ERROR(r.Get("format", &c->format));
  if (c->format != "tiff" && c->format != "png") return FieldError(where, "format", "tiff|png");
  bool write_clean = false;
  if (r.Child("write_clean")) {
    IMPASTO_RETURN_IF_ERROR(r.Get("write_clean", &write_clean));
    c->write_clean = write_clean;
  }
  if (const json* rig = r.Child("rig")) {
    if (rig->is_string()) {
      c->rig = rig->get<std::string>();
      c->rig_override.clear();
    } else {
      Rig inline_rig;
      IMPASTO_RETURN_IF_ERROR(ParseRigObject(*rig, where, &inline_rig));
      if (inline_rig.name.empty()) inline_rig.name = "inline";
      c->rig_override = {inline_rig};
    }
  }
  if (const json* p = r.Child("painting")) {
    Reader pr(*p, where, "painting.");
    IMPASTO_RETURN_IF_ERROR(pr.GetPositive("stroke_height_mm", &c->painting.stroke_height_mm));
    IMPASTO_RETURN_IF_ERROR(pr.GetPositive("stroke_cell_mm", &c->painting.stroke_cell_mm));
    IMPASTO_RETURN_IF_ERROR(pr.GetPositive("edge_width_mm", &c->painting.edge_width_mm));
    IMPASTO_RETURN_IF_ERROR(pr.GetPositive("weave_period_mm", &c->painting.weave_period_mm));
    IMPASTO_RETURN_IF_ERROR(pr.Get("weave_amplitude_mm", &c->painting.weave_amplitude_mm));
    IMPASTO_RETURN_IF_ERROR(pr.Get("ground_mm", &c->painting.ground_mm));
    IMPASTO_RETURN_IF_ERROR(pr.CheckUnknown());
  }
  if (const json* s = r.Child("sphere")) {
    Reader sr(*s, where, "sphere.");
    SphereConfig& sp = c->sphere;
    IMPASTO_RETURN_IF_ERROR(sr.GetPositive("diameter_mm", &sp.diameter_mm));
    std::vector<std::array<double, 2>> centres;
    IMPASTO_RETURN_IF_ERROR(sr.Get("centres_mm", &centres));
    if (sr.Child("centres_mm")) {
      sp.centres_mm.clear();
      for (const auto& xy : centres) sp.centres_mm.emplace_back(xy[0], xy[1]);
    }
    IMPASTO_RETURN_IF_ERROR(sr.GetPositive("mirror_reflectance", &sp.mirror_reflectance));
    IMPASTO_RETURN_IF_ERROR(sr.GetPositive("background_reflectance", &sp.background_reflectance));
    IMPASTO_RETURN_IF_ERROR(sr.GetPositive("lamp_radius_mm", &sp.lamp_radius_mm));
    IMPASTO_RETURN_IF_ERROR(sr.GetPositive("lamp_angular_radius_deg", &sp.lamp_angular_radius_deg));
    IMPASTO_RETURN_IF_ERROR(sr.GetInRange("supersampling", 1, 16, &sp.supersampling));
    IMPASTO_RETURN_IF_ERROR(
        sr.GetInRange("highlight_supersampling", 1, 256, &sp.highlight_supersampling));
    IMPASTO_RETURN_IF_ERROR(sr.GetInRange("psf_sigma_px", 0.0, 10.0, &sp.psf_sigma_px));
    IMPASTO_RETURN_IF_ERROR(sr.CheckUnknown());
  }
  if (const json* l = r.Child("linearity")) {
    Reader lr(*l, where, "linearity.");
    LinearityConfig& li = c->linearity;
    IMPASTO_RETURN_IF_ERROR(lr.GetInRange("steps", 2, 256, &li.steps));
    IMPASTO_RETURN_IF_ERROR(lr.GetPositive("min_fraction", &li.min_fraction));
    IMPASTO_RETURN_IF_ERROR(lr.GetPositive("max_fraction", &li.max_fraction));
    IMPASTO_RETURN_IF_ERROR(lr.GetPositive("target_reflectance", &li.target_reflectance));
    IMPASTO_RETURN_IF_ERROR(lr.GetInRange("wedge_stops", 0.0, 10.0, &li.wedge_stops));
    if (!(li.max_fraction > li.min_fraction)) {
      return FieldError(where, "linearity.max_fraction", "must exceed linearity.min_fraction");
    }
    IMPASTO_RETURN_IF_ERROR(lr.CheckUnknown());
  }
  return r.CheckUnknown();
}

Status ApplySceneFile(const std::filesystem::path& path, SceneConfig* config) {
  IMPASTO_ASSIGN_OR_RETURN(std::string text, ReadText(path));
  return ApplySceneJson(text, path.string(), config);
}

std::filesystem::path RigsDir() {
  // calibration/rigs sits beside calibration/data in the source tree and the install.
  std::filesystem::path beside = CalibrationDataDir().parent_path() / "rigs";
  if (std::filesystem::is_directory(beside)) return beside;
  return SourceDir() / "calibration" / "rigs";
}

Result<Rig> ParseRigJson(std::string_view json_text, std::string_view where) {
  IMPASTO_ASSIGN_OR_RETURN(json j, ParseJson(json_text, where));
  Rig rig;
  IMPASTO_RETURN_IF_ERROR(ParseRigObject(j, where, &rig));
  return rig;
}

Result<Rig> LoadRig(std::string_view name_or_path) {
  std::filesystem::path path(name_or_path);
  const bool looks_like_path = path.has_parent_path() || path.extension() == ".json";
  if (!looks_like_path) path = RigsDir() / (std::string(name_or_path) + ".json");
  if (!std::filesystem::exists(path)) {
    return MakeError(ErrorCode::kNotFound,
                     "rig '" + std::string(name_or_path) + "' not found (looked for " +
                         path.string() + ")",
                     "rig");
  }
  IMPASTO_ASSIGN_OR_RETURN(std::string text, ReadText(path));
  IMPASTO_ASSIGN_OR_RETURN(Rig rig, ParseRigJson(text, path.string()));
  if (rig.name.empty()) rig.name = path.stem().string();
  return rig;
}

Result<ResolvedLamps> ResolveLamps(const SceneConfig& config) {
  Rig rig;
  if (!config.rig_override.empty()) {
    rig = config.rig_override.front();
  } else {
    IMPASTO_ASSIGN_OR_RETURN(rig, LoadRig(config.rig));
  }
  ResolvedLamps out;
  for (const LampSpec& spec : rig.lamps) {
    imaging::Lamp lamp;
    lamp.name = spec.name;
    std::optional<Eigen::Vector3d> position = spec.position_mm;
    if (!position) {
      const double az = spec.azimuth_deg * kDegToRad;
      const double inc = spec.incidence_deg * kDegToRad;
      const Eigen::Vector3d dir(std::sin(inc) * std::cos(az), std::sin(inc) * std::sin(az),
                                std::cos(inc));
      std::optional<double> distance = config.lamp_distance_mm ? config.lamp_distance_mm
                                                               : spec.distance_mm;
      if (distance) position = dir * *distance;
      lamp.direction = dir;
    }
    if (config.lamps_at_infinity) {
      if (position) lamp.direction = position->normalized();
      position.reset();
    }
    if (position) {
      lamp.direction = position->normalized();
      lamp.position_mm = position;
    }
    out.lamps.push_back(lamp);
    out.intensities.push_back(spec.intensity);
  }
  return out;
}

}  // namespace impasto::sim
