// A job's accepted frames on disk, written as they arrive so a job interrupted by a crash
// keeps what the painting was already exposed for: <output>/<name>/frames/NN_LAMP.tif (the
// frame as captured, 16-bit, atomic) and NN_LAMP.json beside it (lamp, controller lamp,
// times, controller dose, frame statistics, the camera's FrameMeta and, for a hardware-timed
// step, the controller's STEP_DONE with host times), the JSON written after the image, so a sidecar
// only ever names a whole image.  A resumed job (`impasto booth resume`) reloads them and
// takes only the frames that are missing.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "capture/capture.h"
#include "common/result.h"
#include "imaging/image.h"

namespace impasto::daemon {

struct SavedFrame {
  std::string lamp;  // bundle lamp name
  int rig_lamp = -1;
  int index = 0;     // position in the job's lamp order
  nlohmann::json meta;
  std::filesystem::path image_path;
};

std::filesystem::path FramesDir(const std::filesystem::path& job_dir);

// The camera's FrameMeta as the sidecar and the frame log record it (capture.h's fields:
// sequence, exposure start and its source, driver timestamp, exposure and gain read back,
// pixel format, stale frames discarded, sequence gap).
nlohmann::json FrameMetaJson(const capture::FrameMeta& meta);

// Writes the image, then its sidecar (both atomic).  `meta` gets lamp, rig_lamp, index and
// the image's file name added.
Status SaveFrame(const std::filesystem::path& job_dir, const std::string& lamp, int rig_lamp,
                 int index, const imaging::ImageU16& image, nlohmann::json meta);

// Every sidecar whose image exists, in index order; a sidecar that does not parse is an
// error naming it.
Result<std::vector<SavedFrame>> ListSavedFrames(const std::filesystem::path& job_dir);

// The lamp names saved so far (for the interrupted job's record); [] when none.
nlohmann::json SavedFrameLamps(const std::filesystem::path& job_dir);

// "" when a job may write into `job_dir`; else why not, when `resume` is false: an archive
// already there (a job of that name completed), or a folder with frames from another job.  A
// resumed job may find both (its own run stopped before filing it).
std::string OutputCollision(const std::filesystem::path& job_dir, bool resume);

}  // namespace impasto::daemon
