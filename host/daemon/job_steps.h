// Internal to host/daemon: the pieces RunJob (job_runner.cpp) strings together.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "calib/bundle.h"
#include "common/result.h"
#include "daemon/dose_ledger.h"
#include "daemon/job_runner.h"
#include "imaging/image.h"

namespace impasto::daemon {

struct CaptureResult {
  std::vector<CapturedFrame> frames;  // lamp frames, in the job's lamp order
  std::optional<imaging::ImageU16> dark;
  std::vector<LampExposure> exposures;
  std::vector<std::string> reused;  // lamps whose frame a resumed job took from disk
  nlohmann::json frame_log = nlohmann::json::array();  // per frame: lamp, mean, clipped
  double capture_ms = 0.0;
};

// Stack from the frames -> ApplyBundle -> Estimate -> WriteArchive -> preview.  Fills the
// result's "archive", "preview", "calibration_version", "estimate_ms", "write_ms" and a short
// "estimator" summary.  The caller has switched the lamps off.
Status ProcessCapture(const JobContext& ctx, const JobSpec& spec, const calib::Bundle& bundle,
                      CaptureResult capture, nlohmann::json* result);

}  // namespace impasto::daemon
