// The processing half of a job: the pipeline's stack, estimator, archive, preview (ProcessJob).
#include <chrono>

#include "archive/archive.h"
#include "common/elapsed.h"
#include "daemon/job_steps.h"
#include "estimator/estimator.h"
#include "render/exports.h"
#include "render/render_io.h"
#include "spectral/library.h"

namespace impasto::daemon {
namespace {

using Clock = SteadyClock;

Status CheckNotCancelled(const JobContext& ctx) {
  if (ctx.progress->cancel.load()) return MakeError(ErrorCode::kInternal, "stopped", "stop request");
  return OkStatus();
}

}  // namespace

nlohmann::json ErrorJson(const Error& e) {
  return {{"code", ErrorCodeName(e.code)}, {"message", e.message}, {"where", e.where}};
}

Status ProcessCapture(const JobContext& ctx, const JobSpec& spec, calib::Bundle& bundle,
                      CaptureResult capture, FramePipeline& pipeline, nlohmann::json* result) {
  // The frames were prepared as they arrived: what is left is the last frame's share, if the
  // worker is still on it, and ApplyBundle's metadata.
  const auto t_stack = Clock::now();
  IMPASTO_ASSIGN_OR_RETURN(imaging::Stack stack, pipeline.Finish(std::move(capture.dark)));
  (*result)["stack_ms"] = MsSince(t_stack);
  (*result)["frames_prepare_ms"] = pipeline.prepare_ms();
  // The stack holds its own 16-bit boards and dark now: the bundle's float ones are not read
  // again, and the estimator's outputs get their memory.
  bundle.white = {};
  bundle.dark.reset();
  IMPASTO_RETURN_IF_ERROR(CheckNotCancelled(ctx));
  estimator::EstimatorOptions options;
  options.threads = ctx.config->estimator_threads;
  if (!bundle.basis_csv.empty()) options.basis_csv = bundle.basis_csv.string();
  const auto t_est = Clock::now();
  IMPASTO_ASSIGN_OR_RETURN(estimator::EstimateResult est, estimator::Estimate(stack, options));
  (*result)["estimate_ms"] = MsSince(t_est);
  // A stop that arrived while the estimator ran: nothing is written, the job is "stopped".
  IMPASTO_RETURN_IF_ERROR(CheckNotCancelled(ctx));

  const auto t_write = Clock::now();
  est.archive.calibration_version = bundle.version_id;
  const std::filesystem::path dir = ctx.config->output / spec.name;
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) return MakeError(ErrorCode::kIo, "cannot create the output folder: " + ec.message(), dir.string());
  const std::filesystem::path archive_path = dir / "painting.exr";
  IMPASTO_RETURN_IF_ERROR(archive::WriteArchive(est.archive, archive_path));  // atomic
  (*result)["archive"] = archive_path.string();
  if (spec.preview) {
    IMPASTO_ASSIGN_OR_RETURN(const spectral::Spectrum lamp,
                             spectral::LoadIlluminant(ctx.config->preview_illuminant));
    IMPASTO_ASSIGN_OR_RETURN(const spectral::Cmfs cmfs, spectral::LoadObserver());
    const render::ColourOptions colour;  // sRGB, colorimetric, 0 EV
    IMPASTO_ASSIGN_OR_RETURN(const imaging::ImageF img,
                             render::DiffusePreview(est.archive, lamp, cmfs, colour));
    const std::filesystem::path preview_path = dir / "preview.png";
    IMPASTO_RETURN_IF_ERROR(render::WriteRender(img, preview_path, {colour.space, 8}));  // atomic
    (*result)["preview"] = preview_path.string();
  }
  (*result)["write_ms"] = MsSince(t_write);
  (*result)["size"] = {stack.width(), stack.height()};
  (*result)["specular_lobe"] = est.archive.specular.present;
  return OkStatus();
}

JobOutcome ProcessJob(std::shared_ptr<CapturedJob> job, const JobContext& ctx) {
  JobOutcome out;
  out.result = std::move(job->result);
  ctx.progress->phase = JobPhase::kProcessing;
  // Zero unless the previous job's processing still held the processing worker.
  out.result["waited_to_process_ms"] = MsSince(job->captured);
  (void)ctx.journal->Append("processing", {{"job", job->spec.name}});
  const Clock::time_point last_frame = job->pipeline->last_frame_at();
  const Status s = ProcessCapture(ctx, job->spec, *job->bundle, std::move(job->capture), *job->pipeline, &out.result);
  if (!s.ok()) {
    out.error = s.error();
    out.result["error"] = ErrorJson(s.error());
  } else {
    out.ok = true;
    // From the last frame's hand-over to the archive and preview written.
    out.result["last_frame_to_archive_ms"] = MsSince(last_frame);
  }
  out.result["total_ms"] = MsSince(job->started);
  return out;
}

JobOutcome RunJob(const ClaimedJob& job, const JobContext& ctx) {
  JobOutcome out = CaptureJob(job, ctx);
  if (!out.captured) return out;
  return ProcessJob(std::move(out.captured), ctx);
}

}  // namespace impasto::daemon
