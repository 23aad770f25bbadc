// Reading white-board frame sets from a directory; writing the white calibration.
#include <algorithm>
#include <map>

#include <nlohmann/json.hpp>

#include "calib/white.h"
#include "common/atomic_file.h"
#include "imaging/image_io.h"
#include "imaging/stack_io.h"

namespace impasto::calib {

namespace fs = std::filesystem;
using nlohmann::json;

Result<std::vector<FrameSet>> ReadFrameSets(const fs::path& dir, std::optional<FrameSet>* dark) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return MakeError(ErrorCode::kNotFound, "not a directory", dir.string());
  if (fs::exists(dir / "manifest.json", ec)) {
    // A stack (the simulator's --scene white): each frame is one lamp's board, plus its dark.
    imaging::StackReadOptions ro;
    ro.load_white = false;
    IMPASTO_ASSIGN_OR_RETURN(imaging::Stack stack, imaging::ReadManifestStack(dir, ro));
    std::vector<FrameSet> out;
    for (imaging::Frame& f : stack.frames) {
      const std::string lamp = f.lamp.name.empty() ? fs::path(f.file).stem().string() : f.lamp.name;
      out.push_back(FrameSet{lamp, {f.file}, {std::move(f.image)}});
    }
    if (stack.dark) *dark = FrameSet{"dark", {"dark (manifest)"}, {std::move(*stack.dark)}};
    return out;
  }
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const std::string x = e.path().extension().string();
    if (e.is_regular_file() && (x == ".png" || x == ".tif" || x == ".tiff")) files.push_back(e.path());
  }
  std::sort(files.begin(), files.end());
  std::map<std::string, FrameSet> by_lamp;
  for (const fs::path& p : files) {
    const std::string stem = p.stem().string();
    const std::string lamp = stem.rfind("dark", 0) == 0 ? "dark" : stem.substr(0, stem.find('@'));
    IMPASTO_ASSIGN_OR_RETURN(auto img, imaging::ReadImageU16(p));
    FrameSet& s = by_lamp[lamp];
    s.lamp = lamp;
    s.files.push_back(p.filename().string());
    s.frames.push_back(std::move(img));
  }
  std::vector<FrameSet> out;
  for (auto& [name, set] : by_lamp) {
    if (name == "dark") {
      *dark = std::move(set);
    } else {
      out.push_back(std::move(set));
    }
  }
  if (out.empty()) {
    return MakeError(ErrorCode::kNotFound, "no white-board frames (<lamp>.tif or <lamp>@<k>.tif)",
                     dir.string());
  }
  return out;
}

Status WriteWhiteCalibration(const WhiteCalibration& cal, const fs::path& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) return MakeError(ErrorCode::kIo, "cannot create the directory: " + ec.message(), dir.string());
  json j;
  j["format"] = "impasto-white";
  j["format_version"] = 1;
  j["units"] = "camera code values, dark frame subtracted";
  json lamps = json::array();
  for (const LampWhite& w : cal.lamps) {
    const std::string mean_file = "white_" + w.lamp + ".exr", std_file = "white_" + w.lamp + "_std.exr";
    IMPASTO_RETURN_IF_ERROR(imaging::WriteImage(w.mean, dir / mean_file));
    IMPASTO_RETURN_IF_ERROR(imaging::WriteImage(w.stddev, dir / std_file));
    json jl = {{"lamp", w.lamp}, {"mean", mean_file}, {"stddev", std_file}, {"frames", w.frames},
               {"rejected_samples", w.rejected_samples}, {"mean_rgb", w.mean_rgb},
               {"flags", w.flags}};
    if (w.falloff_rms >= 0) jl["falloff_rms"] = w.falloff_rms;
    lamps.push_back(jl);
  }
  j["lamps"] = lamps;
  if (cal.dark) {
    IMPASTO_RETURN_IF_ERROR(imaging::WriteImage(*cal.dark, dir / "dark.exr"));
    IMPASTO_RETURN_IF_ERROR(imaging::WriteImage(*cal.dark_stddev, dir / "dark_std.exr"));
    j["dark"] = {{"mean", "dark.exr"}, {"stddev", "dark_std.exr"}, {"files", cal.dark_files}};
  } else {
    j["dark"] = nullptr;
  }
  return WriteFileAtomically(dir / "white.json", j.dump(2) + "\n");
}

}  // namespace impasto::calib
