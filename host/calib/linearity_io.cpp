// Reading an exposure series from a directory; the linearity file (linearity.json).
#include <algorithm>
#include <cmath>
#include <fstream>
#include <regex>
#include <sstream>

#include <nlohmann/json.hpp>

#include "calib/linearity.h"
#include "spectral/csv.h"
#include "common/atomic_file.h"
#include "imaging/image_io.h"
#include "imaging/stack_io.h"

namespace impasto::calib {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

bool IsImage(const fs::path& p) {
  const std::string e = p.extension().string();
  return e == ".png" || e == ".tif" || e == ".tiff" || e == ".PNG" || e == ".TIF" || e == ".TIFF";
}


}  // namespace

Result<ExposureSeries> ReadExposureSeries(const fs::path& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return MakeError(ErrorCode::kNotFound, "not a directory", dir.string());
  if (fs::exists(dir / "manifest.json", ec)) {
    // A simulated series (`impasto simulate --scene linearity`): the manifest has the frames
    // in exposure order; the exposures (capture settings, which a camera would put in EXIF)
    // are in truth/truth.json as relative_exposure, in the same order.
    const fs::path truth = dir / "truth" / "truth.json";
    IMPASTO_ASSIGN_OR_RETURN(std::string text, spectral::ReadFileBytes(truth));
    json t = json::parse(text, nullptr, false);
    if (t.is_discarded() || !t.contains("scene_truth") || !t["scene_truth"].contains("exposures") ||
        !t["scene_truth"]["exposures"].is_array()) {
      return MakeError(ErrorCode::kParse, "no scene_truth.exposures: a stack needs its exposures",
                       truth.string());
    }
    const json& ex = t["scene_truth"]["exposures"];
    imaging::StackReadOptions ro;
    ro.load_white = false;
    IMPASTO_ASSIGN_OR_RETURN(imaging::Stack stack, imaging::ReadManifestStack(dir, ro));
    if (ex.size() != stack.frames.size()) {
      return MakeError(ErrorCode::kParse, "exposures and frames differ in number", truth.string());
    }
    ExposureSeries out;
    for (size_t k = 0; k < ex.size(); ++k) {
      if (!ex[k].contains("relative_exposure") || !ex[k]["relative_exposure"].is_number()) {
        return MakeError(ErrorCode::kParse, "missing relative_exposure",
                         truth.string() + ": exposures[" + std::to_string(k) + "]");
      }
      out.frames.push_back({stack.frames[k].file, ex[k]["relative_exposure"].get<double>(),
                            std::move(stack.frames[k].image)});
    }
    if (stack.dark) out.dark = ExposureFrame{"dark (manifest)", 0.0, std::move(*stack.dark)};
    return out;
  }
  std::vector<std::pair<std::string, double>> list;  // file, exposure_ms
  const fs::path csv = dir / "series.csv";
  if (fs::exists(csv, ec)) {
    IMPASTO_ASSIGN_OR_RETURN(std::string text, spectral::ReadFileBytes(csv));
    std::istringstream in(text);
    std::string line;
    int line_no = 0;
    bool header = true;
    while (std::getline(in, line)) {
      ++line_no;
      if (!line.empty() && line.back() == '\r') line.pop_back();
      if (line.empty() || line[0] == '#') continue;
      const std::string at = csv.string() + ":" + std::to_string(line_no);
      if (header) {
        if (line.rfind("file,exposure_ms", 0) != 0) {
          return MakeError(ErrorCode::kParse, "header must be \"file,exposure_ms\"", at);
        }
        header = false;
        continue;
      }
      const size_t comma = line.find(',');
      if (comma == std::string::npos) return MakeError(ErrorCode::kParse, "expected file,exposure_ms", at);
      char* end = nullptr;
      const std::string num = line.substr(comma + 1);
      const double t = std::strtod(num.c_str(), &end);
      if (end == num.c_str() || !std::isfinite(t) || t < 0) {
        return MakeError(ErrorCode::kParse, "exposure_ms \"" + num + "\" is not a number >= 0", at);
      }
      list.emplace_back(line.substr(0, comma), t);
    }
  } else {
    const std::regex ms_re(R"(.*_([0-9]+(\.[0-9]+)?)ms$)");
    for (const auto& e : fs::directory_iterator(dir, ec)) {
      if (!e.is_regular_file() || !IsImage(e.path())) continue;
      const std::string stem = e.path().stem().string();
      std::smatch m;
      if (stem.rfind("dark", 0) == 0) {
        list.emplace_back(e.path().filename().string(), 0.0);
      } else if (std::regex_match(stem, m, ms_re)) {
        list.emplace_back(e.path().filename().string(), std::stod(m[1].str()));
      } else {
        return MakeError(ErrorCode::kParse,
                         "cannot tell the exposure: name it <name>_<ms>ms or list it in series.csv",
                         e.path().string());
      }
    }
  }
  std::sort(list.begin(), list.end());
  ExposureSeries out;
  for (const auto& [file, t] : list) {
    IMPASTO_ASSIGN_OR_RETURN(auto img, imaging::ReadImageU16(dir / file));
    ExposureFrame f{file, t, std::move(img)};
    if (t == 0.0 || file.rfind("dark", 0) == 0) {
      if (out.dark) return MakeError(ErrorCode::kInvalidArgument, "a second dark frame", file);
      out.dark = std::move(f);
    } else {
      out.frames.push_back(std::move(f));
    }
  }
  if (out.frames.empty()) return MakeError(ErrorCode::kNotFound, "no exposure frames", dir.string());
  return out;
}

Status WriteLinearityJson(const LinearityResult& r, const fs::path& path) {
  json j;
  j["format"] = "impasto-linearity";
  j["format_version"] = 1;
  j["white_level"] = r.white_level;
  j["black_level"] = r.black_level;
  j["black_per_channel"] = r.black_per_channel;
  j["black_source"] = r.black_source;
  j["definition"] = "white_level: lowest code value (over channels) where the median response "
                    "departs from linear by more than 1 %";
  json ch = json::array();
  for (const auto& c : r.channels) {
    ch.push_back({{"threshold", c.threshold}, {"saturation_level", c.saturation_level},
                  {"rms_departure_below_threshold", c.rms_departure}, {"reached", c.reached}});
  }
  j["channels"] = ch;
  json fr = json::array();
  for (size_t k = 0; k < r.files.size(); ++k) {
    fr.push_back({{"file", r.files[k]}, {"exposure_ms", r.exposures_ms[k]},
                  {"median_response", r.median_response[k]}});
  }
  j["frames"] = fr;
  j["linear_frames"] = r.linear_frames;
  return WriteFileAtomically(path, j.dump(2) + "\n");
}

static Result<LinearityResult> ReadLinearityJsonImpl(const fs::path& path) {
  IMPASTO_ASSIGN_OR_RETURN(std::string text, spectral::ReadFileBytes(path));
  json j = json::parse(text, nullptr, false);
  if (j.is_discarded() || !j.is_object() || j.value("format", "") != "impasto-linearity") {
    return MakeError(ErrorCode::kParse, "not an impasto linearity file", path.string());
  }
  LinearityResult r;
  if (!j.contains("white_level") || !j["white_level"].is_number()) {
    return MakeError(ErrorCode::kParse, "missing number", path.string() + ": white_level");
  }
  r.white_level = j["white_level"].get<double>();
  r.black_level = j.value("black_level", 0.0);
  r.black_source = j.value("black_source", "");
  if (!(r.white_level > r.black_level) || !std::isfinite(r.white_level)) {
    return MakeError(ErrorCode::kParse, "white_level must exceed black_level",
                     path.string() + ": white_level");
  }
  return r;
}

Result<LinearityResult> ReadLinearityJson(const fs::path& path) {
  try {  // wrong JSON types throw inside nlohmann's accessors: bad input, reported as such
    return ReadLinearityJsonImpl(path);
  } catch (const json::exception& e) {
    return MakeError(ErrorCode::kParse, std::string("malformed linearity file: ") + e.what(), path.string());
  }
}

}  // namespace impasto::calib
