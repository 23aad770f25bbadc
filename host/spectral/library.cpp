// The project's own tables, found under CalibrationDataDir() (README of calibration/data lists
// them).  Unlike user files, these must carry a sidecar with a checksum: a library table whose
// provenance cannot be shown is refused.
#include "spectral/library.h"

#include <algorithm>
#include <cctype>
#include <filesystem>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "common/paths.h"
#include "spectral/camera_response.h"
#include "spectral/csv.h"
#include "spectral/data_files.h"

namespace impasto::spectral {
namespace {

namespace fs = std::filesystem;

std::string Lower(std::string_view s) {
  std::string out(s);
  std::transform(out.begin(), out.end(), out.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return out;
}

bool LooksLikePath(std::string_view s) {
  std::error_code ec;
  return s.find('/') != std::string_view::npos || Lower(s).ends_with(".csv") ||
         fs::is_regular_file(fs::path(s), ec);
}

Result<Spectrum> Column(const SpectralTable& table, std::string_view name) {
  IMPASTO_ASSIGN_OR_RETURN(const Spectrum* s, table.Find(name));
  return *s;
}

struct IlluminantFile {
  std::string_view name;
  std::string_view file;
};

std::vector<IlluminantFile> IlluminantFiles() {
  std::vector<IlluminantFile> out = {{"A", "illuminants/A.csv"},
                                     {"D50", "illuminants/D50.csv"},
                                     {"D65", "illuminants/D65.csv"}};
  static constexpr std::string_view kFl[] = {"FL1", "FL2", "FL3",  "FL4",  "FL5",  "FL6",
                                             "FL7", "FL8", "FL9", "FL10", "FL11", "FL12"};
  for (std::string_view n : kFl) out.push_back({n, "illuminants/FL.csv"});
  static constexpr std::string_view kLed[] = {"LED-B1",  "LED-B2",   "LED-B3",
                                              "LED-B4",  "LED-B5",   "LED-BH1",
                                              "LED-RGB1", "LED-V1", "LED-V2"};
  for (std::string_view n : kLed) out.push_back({n, "illuminants/LED.csv"});
  return out;
}

// The equal-energy illuminant E is constant; 100 puts it on the scale of the other relative
// SPDs (100 at 560 nm).
constexpr double kEqualEnergyValue = 100.0;

Result<Spectrum> SingleSpectrum(const SpectralTable& table, std::string_view what,
                                std::string_view path) {
  if (table.size() != 1) {
    return MakeError(ErrorCode::kParse,
                     fmt::format("{} file must hold exactly one spectrum, found {}", what,
                                 table.size()),
                     std::string(path));
  }
  return table.at(0);
}

struct CameraEntry {
  std::string name;
  fs::path csv;
};

// The cameras in calibration/data/cameras: every CSV whose sidecar says kind "camera".
std::vector<CameraEntry> CameraEntries() {
  std::vector<CameraEntry> out;
  std::error_code ec;
  const fs::path dir = CalibrationDataDir() / "cameras";
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    const fs::path p = entry.path();
    if (p.extension() != ".json" || p.stem().extension() != ".csv") continue;
    Result<std::string> text = ReadFileBytes(p);
    if (!text.ok()) continue;
    const nlohmann::json j = nlohmann::json::parse(*text, nullptr, false);
    if (j.is_discarded() || !j.is_object() || !j.contains("name") || !j["name"].is_string() ||
        j.value("kind", "") != "camera") {
      continue;
    }
    out.push_back({j["name"].get<std::string>(), p.parent_path() / p.stem()});
  }
  std::sort(out.begin(), out.end(),
            [](const CameraEntry& a, const CameraEntry& b) { return a.name < b.name; });
  return out;
}

Result<CameraSensitivities> CameraFromTable(const SpectralTable& table, std::string name) {
  CameraSensitivities cam;
  cam.name = std::move(name);
  static constexpr std::string_view kChannels[] = {"r", "g", "b"};
  for (size_t c = 0; c < 3; ++c) {
    IMPASTO_ASSIGN_OR_RETURN(cam.rgb[c], Column(table, kChannels[c]));
  }
  return cam;
}

}  // namespace

Result<SpectralTable> LoadLibraryTable(std::string_view relative) {
  const fs::path path = CalibrationDataDir() / fs::path(relative);
  IMPASTO_ASSIGN_OR_RETURN(SpectralTable table, LoadSpectralTable(path));
  if (table.provenance().sha256.empty() || table.provenance().source.empty()) {
    return MakeError(ErrorCode::kParse,
                     "library table has no sidecar with source and sha256 (regenerate it with "
                     "calibration/tools/export_tables.py)",
                     path.string());
  }
  return table;
}

Result<Cmfs> LoadObserver(Observer observer) {
  const std::string_view file = observer == Observer::kCie1931_2deg ? "cmfs/cie1931_2deg.csv"
                                                                    : "cmfs/cie1964_10deg.csv";
  IMPASTO_ASSIGN_OR_RETURN(SpectralTable table, LoadLibraryTable(file));
  Cmfs cmfs;
  IMPASTO_ASSIGN_OR_RETURN(cmfs.x, Column(table, "x_bar"));
  IMPASTO_ASSIGN_OR_RETURN(cmfs.y, Column(table, "y_bar"));
  IMPASTO_ASSIGN_OR_RETURN(cmfs.z, Column(table, "z_bar"));
  return cmfs;
}

std::vector<std::string> IlluminantNames() {
  std::vector<std::string> out;
  for (const IlluminantFile& f : IlluminantFiles()) out.emplace_back(f.name);
  out.emplace_back("E");
  return out;
}

Result<Spectrum> LoadIlluminant(std::string_view name_or_path) {
  if (Lower(name_or_path) == "e") return Spectrum::Constant(kEqualEnergyValue);
  for (const IlluminantFile& f : IlluminantFiles()) {
    if (Lower(f.name) != Lower(name_or_path)) continue;
    IMPASTO_ASSIGN_OR_RETURN(SpectralTable table, LoadLibraryTable(f.file));
    return Column(table, f.name);
  }
  if (LooksLikePath(name_or_path)) {
    IMPASTO_ASSIGN_OR_RETURN(SpectralTable table, LoadSpectralTable(fs::path(name_or_path)));
    return SingleSpectrum(table, "an illuminant", name_or_path);
  }
  std::string known;
  for (const std::string& n : IlluminantNames()) known += (known.empty() ? "" : ", ") + n;
  return MakeError(ErrorCode::kNotFound,
                   fmt::format("unknown illuminant '{}'; known: {}, or a path to a CSV file "
                               "(wavelength_nm + one column)",
                               name_or_path, known),
                   "illuminant");
}

std::vector<std::string> CameraNames() {
  std::vector<std::string> out;
  for (const CameraEntry& e : CameraEntries()) out.push_back(e.name);
  return out;
}

Result<CameraSensitivities> LoadCamera(std::string_view name_or_path) {
  for (const CameraEntry& e : CameraEntries()) {
    if (Lower(e.name) != Lower(name_or_path)) continue;
    const fs::path rel = fs::relative(e.csv, CalibrationDataDir());
    IMPASTO_ASSIGN_OR_RETURN(SpectralTable table, LoadLibraryTable(rel.string()));
    return CameraFromTable(table, e.name);
  }
  if (LooksLikePath(name_or_path)) {
    IMPASTO_ASSIGN_OR_RETURN(SpectralTable table, LoadSpectralTable(fs::path(name_or_path)));
    return CameraFromTable(table, table.name());
  }
  std::string known;
  for (const std::string& n : CameraNames()) known += (known.empty() ? "" : ", ") + n;
  return MakeError(ErrorCode::kNotFound,
                   fmt::format("unknown camera '{}'; known: {}; or a CSV path with columns "
                               "wavelength_nm,r,g,b",
                               name_or_path, known.empty() ? "(none found under " +
                                   (CalibrationDataDir() / "cameras").string() + ")" : known),
                   "camera");
}

Result<SpectralTable> LoadReflectanceSet(std::string_view name_or_path) {
  const std::string key = Lower(name_or_path);
  if (key == "colorchecker") return LoadLibraryTable("reflectances/colorchecker_ohta.csv");
  if (key == "cie2017") return LoadLibraryTable("reflectances/cie2017_99.csv");
  if (key == "rawtoaces190") return LoadLibraryTable("reflectances/rawtoaces_190.csv");
  if (LooksLikePath(name_or_path)) return LoadSpectralTable(fs::path(name_or_path));
  return MakeError(ErrorCode::kNotFound,
                   fmt::format("unknown reflectance set '{}'; known: colorchecker, cie2017, "
                               "rawtoaces190, or a CSV path",
                               name_or_path),
                   "reflectance set");
}

Eigen::Vector3d CameraResponse(const Spectrum& reflectance, const Spectrum& illuminant,
                               const CameraSensitivities& camera) {
  const Spectrum stimulus = reflectance * illuminant;
  return Eigen::Vector3d(Integrate(stimulus, camera.rgb[0]), Integrate(stimulus, camera.rgb[1]),
                         Integrate(stimulus, camera.rgb[2]));
}

Eigen::Matrix3d ResponseMatrix(const std::array<Spectrum, 3>& basis, const Spectrum& illuminant,
                               const CameraSensitivities& camera) {
  Eigen::Matrix3d h;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      h(i, j) = Integrate(illuminant, basis[static_cast<size_t>(j)],
                          camera.rgb[static_cast<size_t>(i)]);
    }
  }
  return h;
}

}  // namespace impasto::spectral
