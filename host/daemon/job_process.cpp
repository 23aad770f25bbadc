// The processing half of a job: stack, bundle, estimator, archive, preview.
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

// The captured frames as the Stack the estimator reads (imaging/stack.h), with the bundle's
// geometry, white frames and levels applied by calib::ApplyBundle.
Result<imaging::Stack> BuildStack(const JobSpec& spec, const calib::Bundle& bundle,
                                  CaptureResult& capture) {
  imaging::Stack stack;
  stack.source = "impastod job " + spec.name;
  stack.format = "impasto-daemon";
  stack.encoding = imaging::Encoding::kLinear;
  for (size_t i = 0; i < capture.frames.size(); ++i) {
    imaging::Frame f;
    f.file = "frame " + std::to_string(i + 1) + " (lamp " + capture.frames[i].lamp + ")";
    f.lamp.name = capture.frames[i].lamp;
    f.image = std::move(capture.frames[i].image);
    stack.frames.push_back(std::move(f));
  }
  IMPASTO_RETURN_IF_ERROR(calib::ApplyBundle(bundle, &stack));
  // The dark frame taken a moment ago describes this exposure's sensor offset and stray light
  // better than the bundle's: it replaces it (METHOD.md eq. 3 subtracts it from every frame).
  if (capture.dark) stack.dark = std::move(*capture.dark);
  return stack;
}

}  // namespace

nlohmann::json ErrorJson(const Error& e) {
  return {{"code", ErrorCodeName(e.code)}, {"message", e.message}, {"where", e.where}};
}

Status ProcessCapture(const JobContext& ctx, const JobSpec& spec, const calib::Bundle& bundle,
                      CaptureResult capture, nlohmann::json* result) {
  IMPASTO_ASSIGN_OR_RETURN(imaging::Stack stack, BuildStack(spec, bundle, capture));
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

}  // namespace impasto::daemon
