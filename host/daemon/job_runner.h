// One job, start to end: calibration bundle -> controller identity -> a dark frame -> per lamp
// (on, settle, frame, off; the frame handed to the job's FramePipeline) -> stack -> Estimate ->
// archive -> preview, the dose going to the ledger as it happens.  The capture and the
// processing halves can run on different threads (CaptureJob, ProcessJob), so the daemon
// processes one job while it captures the next (docs/daemon.md).  The event loop reads each
// half's `JobProgress` for the panel and sets `cancel` on a stop request or a signal.  Every
// exit path of the capture, success or not, leaves the lamps off (the controller is told
// Abort and each lit lamp off).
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

class FramePipeline;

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
  // The booth door (BoothGpio's thread writes them; never reset at a claim): open now, how
  // often it opened (an opening spoils the step in flight: it is retaken once the door
  // closes), and when it last opened (io::MonotonicUs()/1000) for gpio.door.open_limit_s.
  std::atomic<bool> door_open{false};
  std::atomic<uint64_t> door_openings{0};
  std::atomic<int64_t> door_opened_ms{0};
};

struct CapturedJob;  // job_steps.h: a job whose frames are all in, its processing still to run

struct JobOutcome {
  bool ok = false;
  // Not started after all, nothing lit (the controller latched between the claim and the
  // first lamp): the job goes back to the queue, the booth into fault.
  bool requeue = false;
  Error error;              // when !ok
  nlohmann::json result;    // written beside the job in done/ or failed/
  // CaptureJob only: set when every frame is in; ProcessJob finishes the job from it.
  std::shared_ptr<CapturedJob> captured;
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
  // Set by CaptureJob for its own capture: every accepted (or, on resume, reused) frame goes
  // to it at once (frame_pipeline.h).
  FramePipeline* pipeline = nullptr;
};

// Reads and parses a job file; errors name `where` (the job file's name).
Result<JobSpec> ReadJobFile(const std::filesystem::path& path, const std::string& where);

// An Error as the result files and the journal record it: {"code", "message", "where"}.
nlohmann::json ErrorJson(const Error& e);

// The capture half: job file, bundle, pre-flight, dark frame, lamps; each frame goes to the
// job's FramePipeline as it is accepted.  Returns with `captured` set (ok still false) when
// every frame is in, else the failed outcome.  Runs on the daemon's capture worker.
JobOutcome CaptureJob(const ClaimedJob& job, const JobContext& ctx);
// The processing half of a captured job (job_process.cpp): the pipeline's stack -> Estimate ->
// archive -> preview.  `ctx` is the processing worker's (its own progress; no lamp is touched).
JobOutcome ProcessJob(std::shared_ptr<CapturedJob> captured, const JobContext& ctx);
// Both halves in turn on the calling thread.
JobOutcome RunJob(const ClaimedJob& job, const JobContext& ctx);

}  // namespace impasto::daemon
