#include "render/lights.h"
#include "render/parse.h"

#include <charconv>
#include <cmath>
#include <map>

#include "spectral/library.h"

namespace impasto::render {

namespace {

constexpr double kDegToRad = M_PI / 180.0;


// "k=v,k=v" into a map; duplicate or empty keys are errors.
Result<std::map<std::string, std::string>> SplitKeyValues(std::string_view spec,
                                                          const std::string& where) {
  std::map<std::string, std::string> kv;
  size_t pos = 0;
  while (pos <= spec.size()) {
    size_t comma = spec.find(',', pos);
    if (comma == std::string_view::npos) comma = spec.size();
    const std::string_view item = spec.substr(pos, comma - pos);
    const size_t eq = item.find('=');
    if (eq == std::string_view::npos || eq == 0 || eq + 1 == item.size()) {
      return MakeError(ErrorCode::kInvalidArgument,
                       "expected key=value, got '" + std::string(item) + "'", where);
    }
    const std::string key(item.substr(0, eq));
    if (!kv.emplace(key, std::string(item.substr(eq + 1))).second) {
      return MakeError(ErrorCode::kInvalidArgument, "key '" + key + "' given twice", where);
    }
    pos = comma + 1;
  }
  return kv;
}

}  // namespace

SpdLoader DefaultSpdLoader() {
  return [](std::string_view name) { return spectral::LoadIlluminant(name); };
}

Status ValidateSpd(const spectral::Spectrum& spd, const std::string& where) {
  double total = 0.0;
  for (int i = 0; i < spectral::kNumSamples; ++i) {
    if (!std::isfinite(spd[i]) || spd[i] < 0.0) {
      return MakeError(ErrorCode::kOutOfRange,
                       "SPD value at " + std::to_string(static_cast<int>(
                                              spectral::kCanonicalGrid.WavelengthNm(i))) +
                           " nm is negative or not finite",
                       where);
    }
    total += spd[i];
  }
  if (total <= 0.0) return MakeError(ErrorCode::kOutOfRange, "SPD is zero over 400-700 nm", where);
  return OkStatus();
}

Result<Light> ParseLight(std::string_view spec, const spectral::Spectrum& default_spd,
                         const std::string& default_spd_name, const SpdLoader& loader) {
  const std::string where = "--light " + std::string(spec);
  IMPASTO_ASSIGN_OR_RETURN(auto kv, SplitKeyValues(spec, where));
  Light light;
  light.spd = default_spd;
  light.spd_name = default_spd_name;
  std::map<std::string, double> num;
  for (const auto& [key, value] : kv) {
    if (key == "spd") {
      IMPASTO_ASSIGN_OR_RETURN(light.spd, loader(value));
      light.spd_name = value;
      continue;
    }
    if (key != "az" && key != "el" && key != "dist" && key != "x" && key != "y" && key != "z" &&
        key != "i") {
      return MakeError(ErrorCode::kInvalidArgument,
                       "unknown key '" + key + "' (expected az, el, dist, x, y, z, i, spd)",
                       where);
    }
    IMPASTO_ASSIGN_OR_RETURN(num[key], ParseFiniteNumber(value, where + " (" + key + ")"));
  }
  IMPASTO_RETURN_IF_ERROR(ValidateSpd(light.spd, where + " (spd " + light.spd_name + ")"));
  if (num.count("i")) {
    light.intensity = num["i"];
    if (light.intensity < 0.0) {
      return MakeError(ErrorCode::kOutOfRange, "intensity must be >= 0", where);
    }
  }
  const bool angles = num.count("az") || num.count("el");
  const bool cartesian = num.count("x") || num.count("y") || num.count("z");
  if (angles == cartesian) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "give either az=,el= (degrees) or x=,y=,z= (mm), not both or neither", where);
  }
  if (angles) {
    if (!num.count("az") || !num.count("el")) {
      return MakeError(ErrorCode::kInvalidArgument, "both az= and el= are needed", where);
    }
    const double el = num["el"];
    if (el <= 0.0 || el > 90.0) {
      return MakeError(ErrorCode::kOutOfRange,
                       "elevation " + std::to_string(el) +
                           " deg puts the light at or below the canvas plane (need 0 < el <= 90)",
                       where);
    }
    const double az = num["az"] * kDegToRad, elr = el * kDegToRad;
    const Eigen::Vector3d dir(std::cos(elr) * std::cos(az), std::cos(elr) * std::sin(az),
                              std::sin(elr));
    light.direction = dir.normalized();
    if (num.count("dist")) {
      if (num["dist"] <= 0.0) {
        return MakeError(ErrorCode::kOutOfRange, "dist must be > 0 mm", where);
      }
      light.kind = LightKind::kPoint;
      light.position_mm = light.direction * num["dist"];
    }
    return light;
  }
  if (num.count("dist")) {
    return MakeError(ErrorCode::kInvalidArgument, "dist= goes with az=,el=, not x=,y=,z=", where);
  }
  if (!num.count("x") || !num.count("y") || !num.count("z")) {
    return MakeError(ErrorCode::kInvalidArgument, "x=, y= and z= are all needed", where);
  }
  if (num["z"] <= 0.0) {
    return MakeError(ErrorCode::kOutOfRange,
                     "z = " + std::to_string(num["z"]) +
                         " mm puts the light at or below the canvas plane (need z > 0)",
                     where);
  }
  light.kind = LightKind::kPoint;
  light.position_mm = Eigen::Vector3d(num["x"], num["y"], num["z"]);
  light.direction = light.position_mm.normalized();
  return light;
}

Result<Ambient> ParseAmbient(std::string_view spec, const SpdLoader& loader) {
  const std::string where = "--ambient " + std::string(spec);
  const size_t colon = spec.rfind(':');
  if (colon == std::string_view::npos || colon == 0 || colon + 1 == spec.size()) {
    return MakeError(ErrorCode::kInvalidArgument, "expected SPD:level, e.g. D65:0.1", where);
  }
  Ambient ambient;
  ambient.spd_name = std::string(spec.substr(0, colon));
  IMPASTO_ASSIGN_OR_RETURN(ambient.level, ParseFiniteNumber(spec.substr(colon + 1), where));
  if (ambient.level < 0.0) return MakeError(ErrorCode::kOutOfRange, "level must be >= 0", where);
  IMPASTO_ASSIGN_OR_RETURN(ambient.spd, loader(ambient.spd_name));
  IMPASTO_RETURN_IF_ERROR(ValidateSpd(ambient.spd, where));
  return ambient;
}

}  // namespace impasto::render
