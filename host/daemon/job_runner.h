// One job, start to end: calibration bundle -> controller identity -> per lamp (on, settle,
// frame, off) -> a dark frame -> stack -> ApplyBundle -> Estimate -> archive -> preview ->
// dose ledger.  Runs on the daemon's worker thread; the event loop reads `JobProgress` for
// the panel and sets `cancel` on a stop request or a signal.  Every exit path, success or
// not, leaves the lamps off (the controller is told Abort and each lit lamp off).
#pragma once

#include <atomic>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "capture/capture.h"
#include "common/result.h"
#include "daemon/config.h"
#include "daemon/dose_ledger.h"
#include "daemon/journal.h"
#include "daemon/rig_link.h"
#include "daemon/spool.h"
#include "imaging/image.h"
#include "rig/rig_client.h"

namespace impasto::daemon {

enum class JobPhase { kQueued, kCapturing, kProcessing, kFinished };

// Shared between the worker (writer) and the event loop (reader).
struct JobProgress {
  std::atomic<JobPhase> phase{JobPhase::kQueued};
  std::atomic<int> current_lamp{-1};  // rig lamp index lit now, -1 when all are off
  std::atomic<bool> cancel{false};    // set by the loop: stop request or SIGTERM/SIGINT
  std::atomic<bool> pause{false};     // set by the loop: hold before the next lamp, lamps off
  std::atomic<bool> held{false};      // set by the worker while it holds for a pause
  std::atomic<int> lamps_done{0};     // frames accepted (or reused on resume) so far
  std::atomic<int> lamps_total{0};
};

struct JobOutcome {
  bool ok = false;
  // Not started after all, nothing lit (the controller latched between the claim and the
  // first lamp): the job goes back to the queue, the booth into fault.
  bool requeue = false;
  Error error;              // when !ok
  nlohmann::json result;    // written beside the job in done/ or failed/
};

// Builds the configured camera ("sim:DIR", "v4l2:/dev/videoN", "libcamera:ID").
Result<std::unique_ptr<capture::Camera>> MakeCamera(const std::string& spec);


struct CapturedFrame {
  std::string lamp;     // bundle lamp name ("" for the dark frame)
  int rig_lamp = -1;
  imaging::ImageU16 image;
};

// The job's context: borrowed for the length of RunJob.
struct JobContext {
  const DaemonConfig* config = nullptr;
  rig::RigClient* rig = nullptr;
  Journal* journal = nullptr;
  JobProgress* progress = nullptr;
  RigLink* link = nullptr;     // disturbances(): controller events during a step
  DoseLedger* ledger = nullptr;
};

// Reads and parses a job file; errors name `where` (the job file's name).
Result<JobSpec> ReadJobFile(const std::filesystem::path& path, const std::string& where);

// An Error as the result files and the journal record it: {"code", "message", "where"}.
nlohmann::json ErrorJson(const Error& e);

JobOutcome RunJob(const ClaimedJob& job, const JobContext& ctx);

}  // namespace impasto::daemon
