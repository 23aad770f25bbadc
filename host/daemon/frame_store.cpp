#include "daemon/frame_store.h"

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "common/atomic_file.h"
#include "imaging/image_io.h"

namespace impasto::daemon {
namespace {

std::string Stem(int index, const std::string& lamp) {
  char prefix[16];
  std::snprintf(prefix, sizeof prefix, "%02d_", index);
  return prefix + lamp;
}

}  // namespace

std::filesystem::path FramesDir(const std::filesystem::path& job_dir) { return job_dir / "frames"; }

nlohmann::json FrameMetaJson(const capture::FrameMeta& m) {
  auto known = [](int64_t v) { return v >= 0 ? nlohmann::json(v) : nlohmann::json(); };
  auto read_back = [](double v) { return v > 0.0 ? nlohmann::json(v) : nlohmann::json(); };
  return {{"sequence", known(m.sequence)},
          {"exposure_start_us", known(m.exposure_start_us)},
          {"start_source", m.start_source},
          {"timestamp_us", known(m.timestamp_us)},
          {"exposure_us", read_back(m.exposure_us)},
          {"analogue_gain", read_back(m.analogue_gain)},
          {"pixel_format", m.pixel_format},
          {"stale_discarded", m.stale_discarded},
          {"sequence_gap", m.sequence_gap}};
}

Status SaveFrame(const std::filesystem::path& job_dir, const std::string& lamp, int rig_lamp,
                 int index, const imaging::ImageU16& image, nlohmann::json meta) {
  const std::filesystem::path dir = FramesDir(job_dir);
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) return MakeError(ErrorCode::kIo, "cannot create the frames folder: " + ec.message(), dir.string());
  const std::string stem = Stem(index, lamp);
  const std::filesystem::path image_path = dir / (stem + ".tif");
  IMPASTO_RETURN_IF_ERROR(imaging::WriteImage(image, image_path));
  meta["lamp"] = lamp;
  meta["rig_lamp"] = rig_lamp;
  meta["index"] = index;
  meta["image"] = image_path.filename().string();
  return WriteFileAtomically(dir / (stem + ".json"), meta.dump(2) + "\n");
}

Result<std::vector<SavedFrame>> ListSavedFrames(const std::filesystem::path& job_dir) {
  std::vector<SavedFrame> out;
  const std::filesystem::path dir = FramesDir(job_dir);
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec)) return out;
  for (const auto& entry : std::filesystem::directory_iterator(dir, ec)) {
    const std::filesystem::path p = entry.path();
    if (p.extension() != ".json" || p.filename().string().rfind('.', 0) == 0) continue;
    std::ifstream in(p);
    std::stringstream ss;
    ss << in.rdbuf();
    nlohmann::json meta = nlohmann::json::parse(ss.str(), nullptr, false);
    if (meta.is_discarded() || !meta.is_object() || !meta.contains("lamp") ||
        !meta["lamp"].is_string() || !meta.contains("index") || !meta["index"].is_number_integer() ||
        !meta.contains("image") || !meta["image"].is_string()) {
      return MakeError(ErrorCode::kParse, "not a frame record (lamp, index, image)", p.string());
    }
    SavedFrame f;
    f.lamp = meta["lamp"].get<std::string>();
    f.rig_lamp = meta.value("rig_lamp", -1);
    f.index = meta["index"].get<int>();
    f.image_path = dir / meta["image"].get<std::string>();
    f.meta = std::move(meta);
    if (!std::filesystem::exists(f.image_path, ec)) continue;  // the image never landed
    out.push_back(std::move(f));
  }
  std::sort(out.begin(), out.end(), [](const SavedFrame& a, const SavedFrame& b) { return a.index < b.index; });
  return out;
}

nlohmann::json SavedFrameLamps(const std::filesystem::path& job_dir) {
  nlohmann::json lamps = nlohmann::json::array();
  auto frames = ListSavedFrames(job_dir);
  if (!frames.ok()) return lamps;
  for (const SavedFrame& f : *frames) lamps.push_back(f.lamp);
  return lamps;
}

std::string OutputCollision(const std::filesystem::path& job_dir, bool resume) {
  std::error_code ec;
  // A resumed job may find its own archive: the run it resumes was stopped after writing it
  // and before filing the job.  Its frames are all there; processing them again replaces the
  // archive atomically with the same result, and the job is filed.
  if (!resume && std::filesystem::exists(job_dir / "painting.exr", ec)) {
    return "its output " + (job_dir / "painting.exr").string() + " already exists (a job of that name completed)";
  }
  if (!resume && std::filesystem::exists(FramesDir(job_dir), ec)) {
    return "its output folder " + job_dir.string() +
           " already holds frames of another run (resume that one with `impasto booth resume`, or rename the job)";
  }
  return "";
}

}  // namespace impasto::daemon
