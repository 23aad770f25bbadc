#include "sim/truth.h"

#include <cmath>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "imaging/image_io.h"
#include "spectral/table.h"

namespace impasto::sim {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

Result<Eigen::Vector3d> ReadVec(const json& j, const std::string& where) {
  if (!j.is_array() || j.size() != 3 || !j[0].is_number() || !j[1].is_number() ||
      !j[2].is_number()) {
    return MakeError(ErrorCode::kParse, "expected [x, y, z]", where);
  }
  return Eigen::Vector3d(j[0].get<double>(), j[1].get<double>(), j[2].get<double>());
}

}  // namespace

Result<Truth> ReadTruth(const fs::path& dir_in) {
  const fs::path dir = fs::exists(dir_in / "truth" / "truth.json") ? dir_in / "truth" : dir_in;
  const fs::path json_path = dir / "truth.json";
  std::ifstream in(json_path, std::ios::binary);
  if (!in) return MakeError(ErrorCode::kNotFound, "no truth.json", json_path.string());
  std::ostringstream ss;
  ss << in.rdbuf();
  Truth t;
  t.json_text = ss.str();
  json j;
  try {
    j = json::parse(t.json_text);
  } catch (const json::parse_error& e) {
    return MakeError(ErrorCode::kParse, std::string("invalid JSON: ") + e.what(), json_path.string());
  }
  const std::string where = json_path.string();
  try {
    if (j.at("format").get<std::string>() != "impasto-sim-truth") {
      return MakeError(ErrorCode::kParse, "field 'format' is not impasto-sim-truth", where);
    }
    if (j.at("format_version").get<int>() != 1) {
      return MakeError(ErrorCode::kUnsupported, "unknown format_version", where);
    }
    t.scene = j.at("scene").get<std::string>();
    t.seed = j.at("seed").get<uint64_t>();
    t.width = j.at("width").get<int>();
    t.height = j.at("height").get<int>();
    t.pixel_pitch_mm = j.at("pixel_pitch_mm").get<double>();
    t.gamma_rad = j.at("gamma_rad").get<double>();
    t.beta = j.at("beta").get<double>();
    t.refractive_index = j.at("refractive_index").get<double>();
    t.illuminant = j.at("illuminant").get<std::string>();
    t.camera = j.at("camera").get<std::string>();
    const json& lamps = j.at("lamps");
    for (size_t i = 0; i < lamps.size(); ++i) {
      const std::string lw = where + ": lamps[" + std::to_string(i) + "]";
      imaging::Lamp lamp;
      lamp.name = lamps[i].at("name").get<std::string>();
      IMPASTO_ASSIGN_OR_RETURN(lamp.direction, ReadVec(lamps[i].at("direction"), lw + ".direction"));
      if (!lamps[i].at("position_mm").is_null()) {
        IMPASTO_ASSIGN_OR_RETURN(Eigen::Vector3d p,
                                 ReadVec(lamps[i].at("position_mm"), lw + ".position_mm"));
        lamp.position_mm = p;
      }
      t.lamps.push_back(lamp);
      t.lamp_intensities.push_back(lamps[i].at("intensity").get<double>());
    }
    const json& files = j.at("files");
    for (const auto& f : files.at("clean_frames")) t.clean_frames.push_back(dir / f.get<std::string>());
    if (files.contains("normals")) {
      IMPASTO_ASSIGN_OR_RETURN(t.normals, imaging::ReadImageF(dir / files.at("normals").get<std::string>()));
      IMPASTO_ASSIGN_OR_RETURN(t.regions,
                               imaging::ReadImageU16(dir / files.at("regions").get<std::string>()));
      IMPASTO_ASSIGN_OR_RETURN(spectral::SpectralTable palette,
                               spectral::LoadSpectralTable(dir / files.at("palette").get<std::string>()));
      t.region_names = palette.names();
      t.region_spectra = palette.spectra();
      if (files.contains("coefficients")) {
        IMPASTO_ASSIGN_OR_RETURN(
            imaging::ImageF coeff, imaging::ReadImageF(dir / files.at("coefficients").get<std::string>()));
        t.coefficients = std::move(coeff);
        IMPASTO_ASSIGN_OR_RETURN(spectral::SpectralTable basis,
                                 spectral::LoadSpectralTable(dir / files.at("basis").get<std::string>()));
        if (basis.size() != 3) return MakeError(ErrorCode::kParse, "basis needs 3 spectra", where);
        t.basis = std::array<spectral::Spectrum, 3>{basis.at(0), basis.at(1), basis.at(2)};
      }
    }
  } catch (const json::exception& e) {
    return MakeError(ErrorCode::kParse, std::string("missing or malformed field: ") + e.what(), where);
  }
  if (t.has_painting()) {
    if (t.normals.width() != t.width || t.normals.height() != t.height ||
        t.normals.channels() != 3) {
      return MakeError(ErrorCode::kParse, "normals.exr does not match width x height x 3", where);
    }
    if (!t.regions.SameSize(t.normals) || t.regions.channels() != 1) {
      return MakeError(ErrorCode::kParse, "regions.png does not match the normals", where);
    }
    for (uint16_t r : t.regions.samples()) {
      if (r >= t.region_spectra.size()) {
        return MakeError(ErrorCode::kParse,
                         "region id " + std::to_string(r) + " has no row in palette.csv", where);
      }
    }
    for (float v : t.normals.samples()) {
      if (!std::isfinite(v)) return MakeError(ErrorCode::kParse, "normals.exr holds NaN/Inf", where);
    }
  }
  return t;
}

}  // namespace impasto::sim
