// Writing and loading the calibration bundle (bundle.h describes the layout).
#include "calib/bundle.h"
#include "spectral/csv.h"

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <ctime>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "calib/lights.h"
#include "calib/linearity.h"
#include "calib/lp_file.h"
#include "common/atomic_file.h"
#include "imaging/image_io.h"
#include "spectral/sha256.h"

namespace impasto::calib {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {


Result<json> ReadJson(const fs::path& p) {
  IMPASTO_ASSIGN_OR_RETURN(std::string text, spectral::ReadFileBytes(p));
  json j = json::parse(text, nullptr, false);
  if (j.is_discarded()) return MakeError(ErrorCode::kParse, "not valid JSON", p.string());
  return j;
}

std::string SpectrumCsv(const std::vector<std::string>& names,
                        const std::vector<const spectral::Spectrum*>& columns) {
  std::string out = "wavelength_nm";
  for (const auto& n : names) out += "," + n;
  out += "\n";
  char buf[40];
  for (int i = 0; i < spectral::kNumSamples; ++i) {
    std::snprintf(buf, sizeof buf, "%g", spectral::kCanonicalGrid.WavelengthNm(i));
    out += buf;
    for (const auto* s : columns) {
      std::snprintf(buf, sizeof buf, ",%.17g", (*s)[i]);
      out += buf;
    }
    out += "\n";
  }
  return out;
}

std::string UtcNow() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

json Vec(const Eigen::Vector3d& v) { return json::array({v.x(), v.y(), v.z()}); }

// The version id: SHA-256 over the manifest without the fields that do not describe the
// calibration (its own id, the creation time), keys sorted by nlohmann's std::map.
std::string VersionId(json manifest) {
  manifest.erase("version_id");
  manifest.erase("created_utc");
  return spectral::Sha256Hex(manifest.dump()).substr(0, 16);
}

}  // namespace

static Result<WrittenBundle> WriteBundleImpl(const BundleInputs& in, const fs::path& root) {
  IMPASTO_ASSIGN_OR_RETURN(LightCalibration lights, ReadLightsJson(in.lights_json));
  std::error_code ec;
  fs::create_directories(root, ec);
  if (ec) return MakeError(ErrorCode::kIo, "cannot create the bundle root: " + ec.message(), root.string());
  const fs::path tmp = root / (".tmp-" + std::to_string(::getpid()) + "-" +
                               std::to_string(std::chrono::steady_clock::now().time_since_epoch().count()));
  fs::create_directory(tmp, ec);
  if (ec) return MakeError(ErrorCode::kIo, "cannot create " + tmp.string() + ": " + ec.message(), root.string());
  struct Cleanup {
    fs::path p;
    ~Cleanup() { std::error_code e; if (!p.empty()) fs::remove_all(p, e); }
  } cleanup{tmp};

  json m;
  m["format"] = "impasto-calibration";
  m["format_version"] = kBundleFormatVersion;
  m["created_utc"] = UtcNow();
  m["frame"] = "canvas: origin at the canvas centre, x right, y up, z toward the camera, mm";
  m["pixel_pitch_mm"] = lights.camera.pixel_pitch_mm;
  m["camera_distance_mm"] = lights.camera.camera_distance_mm;
  m["white_reflectance"] = in.white_reflectance;
  json files = json::object();
  auto put = [&](const std::string& name, const std::string& bytes) -> Status {
    IMPASTO_RETURN_IF_ERROR(WriteFileAtomically(tmp / name, bytes));
    files[name] = spectral::Sha256Hex(bytes);
    return OkStatus();
  };
  auto copy = [&](const fs::path& from, const std::string& name) -> Status {
    IMPASTO_ASSIGN_OR_RETURN(std::string bytes, spectral::ReadFileBytes(from));
    return put(name, bytes);
  };
  IMPASTO_RETURN_IF_ERROR(copy(in.lights_json, "lights.json"));
  std::vector<LpEntry> lp;
  for (const auto& l : lights.lamps) lp.push_back({l.name, l.direction});
  IMPASTO_RETURN_IF_ERROR(put("lights.lp", LpText(lp)));

  // White frames: per lamp of the light file, by name.
  std::map<std::string, std::string> white_of;
  std::map<std::string, double> centre_level;
  if (!in.white_dir.empty()) {
    IMPASTO_ASSIGN_OR_RETURN(json w, ReadJson(in.white_dir / "white.json"));
    if (w.value("format", "") != "impasto-white") {
      return MakeError(ErrorCode::kParse, "not a white calibration", (in.white_dir / "white.json").string());
    }
    for (const auto& jl : w["lamps"]) {
      const std::string lamp = jl.value("lamp", ""), file = jl.value("mean", "");
      IMPASTO_RETURN_IF_ERROR(copy(in.white_dir / file, file));
      white_of[lamp] = file;
      const auto rgb = jl.value("mean_rgb", std::vector<double>{0, 0, 0});
      centre_level[lamp] = rgb.size() == 3 ? rgb[1] : 0.0;  // green: closest to luminance
    }
    if (w.contains("dark") && w["dark"].is_object()) {
      IMPASTO_RETURN_IF_ERROR(copy(in.white_dir / "dark.exr", "dark.exr"));
      m["dark"] = "dark.exr";
    }
  }
  json lamps = json::array();
  for (const auto& l : lights.lamps) {
    json jl = {{"name", l.name}, {"direction", Vec(l.direction)}};
    jl["position_mm"] = l.position_mm ? Vec(*l.position_mm) : json(nullptr);
    if (!white_of.empty()) {
      if (!white_of.count(l.name)) {
        return MakeError(ErrorCode::kNotFound, "no white-board frame for lamp " + l.name,
                         (in.white_dir / "white.json").string());
      }
      jl["white"] = white_of[l.name];
    }
    if (in.lux.count(l.name)) {
      jl["illuminance_lux"] = in.lux.at(l.name);
      jl["illuminance_source"] = "entered: lux meter at the canvas centre";
    } else if (in.lux_per_code > 0.0 && centre_level.count(l.name)) {
      jl["illuminance_lux"] = in.lux_per_code * centre_level[l.name] / in.white_reflectance;
      char src[120];
      std::snprintf(src, sizeof src, "white board: %g lux per code value x centre level / reflectance %g",
                    in.lux_per_code, in.white_reflectance);
      jl["illuminance_source"] = src;
    }
    lamps.push_back(jl);
  }
  for (const auto& [name, v] : in.lux) {
    bool known = false;
    for (const auto& l : lights.lamps) known = known || l.name == name;
    if (!known) return MakeError(ErrorCode::kNotFound, "--lux names lamp " + name + ", not in the light file", "--lux");
  }
  m["lamps"] = lamps;
  if (!in.linearity_json.empty()) {
    IMPASTO_ASSIGN_OR_RETURN(LinearityResult lin, ReadLinearityJson(in.linearity_json));
    IMPASTO_RETURN_IF_ERROR(copy(in.linearity_json, "linearity.json"));
    m["white_level"] = lin.white_level;
    m["black_level"] = lin.black_level;
  }
  if (!in.camera.empty()) {
    IMPASTO_ASSIGN_OR_RETURN(auto cam, spectral::LoadCamera(in.camera));
    IMPASTO_RETURN_IF_ERROR(put("camera.csv", SpectrumCsv({"r", "g", "b"}, {&cam.rgb[0], &cam.rgb[1], &cam.rgb[2]})));
    m["camera"] = {{"name", cam.name}, {"file", "camera.csv"}};
  }
  if (!in.illuminant.empty()) {
    IMPASTO_ASSIGN_OR_RETURN(auto spd, spectral::LoadIlluminant(in.illuminant));
    IMPASTO_RETURN_IF_ERROR(put("illuminant.csv", SpectrumCsv({"spd"}, {&spd})));
    m["illuminant"] = {{"name", fs::path(in.illuminant).stem().string()}, {"file", "illuminant.csv"}};
  }
  if (!in.basis_csv.empty()) {
    IMPASTO_RETURN_IF_ERROR(copy(in.basis_csv, "basis.csv"));
    if (fs::exists(in.basis_csv.string() + ".json", ec)) {
      IMPASTO_RETURN_IF_ERROR(copy(in.basis_csv.string() + ".json", "basis.csv.json"));
    }
    m["basis"] = "basis.csv";
  }
  m["files"] = files;
  const std::string id = VersionId(m);
  m["version_id"] = id;
  IMPASTO_RETURN_IF_ERROR(WriteFileAtomically(tmp / "bundle.json", m.dump(2) + "\n"));

  WrittenBundle out{id, root / id, false};
  if (fs::exists(out.dir / "bundle.json", ec)) {
    out.unchanged = true;  // same content, same version: keep the one archives may name
  } else {
    fs::rename(tmp, out.dir, ec);
    if (ec) return MakeError(ErrorCode::kIo, "cannot rename the bundle into place: " + ec.message(), out.dir.string());
    cleanup.p.clear();
  }
  // Point `current` at it: a new symlink renamed over the old one (rename(2) is atomic).
  const fs::path link_tmp = root / (".current-" + std::to_string(::getpid()));
  fs::remove(link_tmp, ec);
  fs::create_directory_symlink(id, link_tmp, ec);
  if (!ec) fs::rename(link_tmp, root / "current", ec);
  if (ec) return MakeError(ErrorCode::kIo, "cannot update the current link: " + ec.message(), (root / "current").string());
  return out;
}

static Result<Bundle> LoadBundleImpl(const fs::path& path) {
  std::error_code ec;
  fs::path dir = path;
  if (!fs::exists(dir / "bundle.json", ec) && fs::exists(dir / "current" / "bundle.json", ec)) {
    dir = fs::canonical(dir / "current", ec);
  }
  const fs::path manifest = dir / "bundle.json";
  IMPASTO_ASSIGN_OR_RETURN(json m, ReadJson(manifest));
  const std::string where = manifest.string();
  if (!m.is_object() || m.value("format", "") != "impasto-calibration") {
    return MakeError(ErrorCode::kParse, "not a calibration bundle (field \"format\")", where);
  }
  Bundle b;
  b.dir = dir;
  b.format_version = m.value("format_version", 0);
  if (b.format_version < 1 || b.format_version > kBundleFormatVersion) {
    return MakeError(ErrorCode::kUnsupported,
                     "bundle format_version " + std::to_string(b.format_version) +
                         " (this build reads 1.." + std::to_string(kBundleFormatVersion) + ")",
                     where + ": format_version");
  }
  b.version_id = m.value("version_id", "");
  if (b.version_id != VersionId(m)) {
    return MakeError(ErrorCode::kParse, "version_id does not match the manifest's content: the "
                     "manifest was edited by hand; rebuild the bundle", where + ": version_id");
  }
  const json files = m.value("files", json::object());
  for (const auto& [name, sum] : files.items()) {
    IMPASTO_ASSIGN_OR_RETURN(std::string bytes, spectral::ReadFileBytes(dir / name));
    if (spectral::Sha256Hex(bytes) != sum.get<std::string>()) {
      return MakeError(ErrorCode::kParse, "checksum differs from the manifest: the file changed "
                       "after the bundle was made", (dir / name).string());
    }
  }
  b.created_utc = m.value("created_utc", "");
  b.pixel_pitch_mm = m.value("pixel_pitch_mm", 0.0);
  b.camera_distance_mm = m.value("camera_distance_mm", 0.0);
  b.white_reflectance = m.value("white_reflectance", 1.0);
  for (const auto& jl : m.value("lamps", json::array())) {
    BundleLamp l;
    l.name = jl.value("name", "");
    const auto d = jl.value("direction", std::vector<double>{});
    if (d.size() != 3) return MakeError(ErrorCode::kParse, "lamp direction", where + ": lamps." + l.name);
    l.direction = Eigen::Vector3d(d[0], d[1], d[2]);
    if (jl.contains("position_mm") && jl["position_mm"].is_array()) {
      const auto p = jl["position_mm"].get<std::vector<double>>();
      if (p.size() == 3) l.position_mm = Eigen::Vector3d(p[0], p[1], p[2]);
    }
    if (jl.contains("illuminance_lux")) l.illuminance_lux = jl["illuminance_lux"].get<double>();
    l.illuminance_source = jl.value("illuminance_source", "");
    if (jl.contains("white")) {
      IMPASTO_ASSIGN_OR_RETURN(auto w, imaging::ReadImageF(dir / jl["white"].get<std::string>()));
      b.white.push_back(std::move(w));
    }
    b.lamps.push_back(std::move(l));
  }
  if (!b.white.empty() && b.white.size() != b.lamps.size()) {
    return MakeError(ErrorCode::kParse, "some lamps have a white frame and some not", where + ": lamps");
  }
  if (m.contains("dark")) {
    IMPASTO_ASSIGN_OR_RETURN(auto d, imaging::ReadImageF(dir / m["dark"].get<std::string>()));
    b.dark = std::move(d);
  }
  if (m.contains("white_level")) b.white_level = m["white_level"].get<double>();
  if (m.contains("black_level")) b.black_level = m["black_level"].get<double>();
  if (m.contains("camera")) {
    IMPASTO_ASSIGN_OR_RETURN(auto cam, spectral::LoadCamera((dir / "camera.csv").string()));
    cam.name = m["camera"].value("name", cam.name);
    b.camera = std::move(cam);
  }
  if (m.contains("illuminant")) {
    IMPASTO_ASSIGN_OR_RETURN(auto spd, spectral::LoadIlluminant((dir / "illuminant.csv").string()));
    b.illuminant = spd;
    b.illuminant_name = m["illuminant"].value("name", "");
  }
  if (m.contains("basis")) b.basis_csv = dir / m["basis"].get<std::string>();
  return b;
}

Result<WrittenBundle> WriteBundle(const BundleInputs& in, const fs::path& root) {
  try {  // a white.json with fields of the wrong JSON type throws inside nlohmann's accessors
    return WriteBundleImpl(in, root);
  } catch (const nlohmann::json::exception& e) {
    return MakeError(ErrorCode::kParse, std::string("malformed input: ") + e.what(),
                     in.white_dir.string());
  }
}

Result<Bundle> LoadBundle(const fs::path& path) {
  // A manifest with a field of the wrong JSON type throws inside nlohmann's accessors; that
  // is bad input, reported as such.
  try {
    return LoadBundleImpl(path);
  } catch (const nlohmann::json::exception& e) {
    return MakeError(ErrorCode::kParse, std::string("malformed manifest: ") + e.what(),
                     (path / "bundle.json").string());
  }
}

}  // namespace impasto::calib
