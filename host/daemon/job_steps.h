// Internal to host/daemon: the pieces CaptureJob (job_runner.cpp) and ProcessJob
// (job_process.cpp) string together.
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "calib/bundle.h"
#include "common/elapsed.h"
#include "common/result.h"
#include "daemon/dose_ledger.h"
#include "daemon/frame_pipeline.h"
#include "daemon/job_runner.h"
#include "imaging/image.h"

namespace impasto::daemon {

struct CaptureResult {
  // Lamp frames, in the job's lamp order; their images moved into the job's FramePipeline.
  std::vector<CapturedFrame> frames;
  std::optional<imaging::ImageU16> dark;
  std::vector<LampExposure> exposures;
  std::vector<std::string> reused;  // lamps whose frame a resumed job took from disk
  nlohmann::json frame_log = nlohmann::json::array();  // per frame: lamp, mean, clipped
  double capture_ms = 0.0;
};

// A job whose frames are all in (CaptureJob's hand-over to ProcessJob).  The pipeline borrows
// `bundle`, so both live here, on the heap, until the processing ends.
struct CapturedJob {
  JobSpec spec;
  std::unique_ptr<calib::Bundle> bundle;
  std::unique_ptr<FramePipeline> pipeline;  // holds the frames' images (CaptureResult's are empty)
  CaptureResult capture;
  nlohmann::json result;  // the outcome's result so far
  SteadyClock::time_point started;  // the job's start, for total_ms
  SteadyClock::time_point captured;  // when CaptureJob handed it over
};

// The pipeline's stack -> Estimate -> WriteArchive -> preview.  Fills the result's "archive",
// "preview", "estimate_ms", "stack_ms" (what was left of the stack's preparation after the
// last frame), "write_ms", "size" and "specular_lobe".  The lamps are off and take no part.
// The bundle's white and dark frames are released once the stack is made (120 B per pixel at
// 9 lamps: docs/daemon.md "Processing as frames arrive").
Status ProcessCapture(const JobContext& ctx, const JobSpec& spec, calib::Bundle& bundle,
                      CaptureResult capture, FramePipeline& pipeline, nlohmann::json* result);

}  // namespace impasto::daemon
