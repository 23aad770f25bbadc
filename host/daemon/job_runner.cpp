// RunJob: the capture half (lamps, camera, frame checks) and the job's bookkeeping; the
// processing half is job_process.cpp.
#include "daemon/job_runner.h"

#include <chrono>
#include <fstream>
#include <sstream>
#include <thread>

#include "common/elapsed.h"
#include "daemon/frame_check.h"
#include "daemon/job_steps.h"
#include "protocol/messages.h"

namespace impasto::daemon {
namespace {

using Clock = SteadyClock;

// A stop or a lost link ends the capture at the next check, at most 10 ms later.
Status CheckAlive(const JobContext& ctx) {
  if (ctx.progress->cancel.load()) return MakeError(ErrorCode::kInternal, "stopped", "stop request");
  if (!ctx.rig->connected()) {
    return MakeError(ErrorCode::kDevice, "lamp controller link lost", ctx.config->rig);
  }
  return OkStatus();
}

Status Wait(const JobContext& ctx, double ms) {
  const auto end = Clock::now() + std::chrono::microseconds(static_cast<int64_t>(ms * 1000.0));
  while (true) {
    IMPASTO_RETURN_IF_ERROR(CheckAlive(ctx));
    const auto now = Clock::now();
    if (now >= end) return OkStatus();
    std::this_thread::sleep_for(std::min<Clock::duration>(end - now, std::chrono::milliseconds(10)));
  }
}

// A rig error as the job reports it: the link is named when it is the link that failed.
Error RigError(const JobContext& ctx, Error e, const std::string& what) {
  if (!ctx.rig->connected()) return MakeError(ErrorCode::kDevice, "lamp controller link lost during " + what, ctx.config->rig);
  e.message = what + ": " + e.message;
  if (e.where.empty()) e.where = ctx.config->rig;
  return e;
}

class Capture {
 public:
  Capture(const JobContext& ctx, capture::Camera* camera, FrameLimits limits)
      : ctx_(ctx), camera_(camera), limits_(limits) {}

  Status Lamp(const calib::BundleLamp& lamp, int rig_lamp, int index) {
    IMPASTO_RETURN_IF_ERROR(CheckAlive(ctx_));
    const LampTiming timing = TimingFor(*ctx_.config, lamp.name);
    auto before = ctx_.rig->GetDose(rig_lamp);
    LampExposure e;
    e.lamp = lamp.name;
    e.rig_lamp = rig_lamp;
    e.illuminance_lux = lamp.illuminance_lux;
    out_.exposures.push_back(e);
    const auto t_request = Clock::now();
    if (Status s = ctx_.rig->SetLamp(rig_lamp, true); !s.ok()) {
      // Refused (a NAK on a live link): the lamp never lit.  Otherwise the command may have
      // reached the controller: the time counts as lit.
      if (ctx_.rig->connected() && s.error().code == ErrorCode::kDevice) out_.exposures.pop_back();
      else lit_since_ = t_request;
      return RigError(ctx_, s.error(), "switching lamp " + lamp.name + " on");
    }
    lit_since_ = Clock::now();
    ctx_.progress->current_lamp = rig_lamp;
    (void)ctx_.journal->Append("lamp_on", {{"lamp", lamp.name}, {"rig_lamp", rig_lamp}});
    IMPASTO_RETURN_IF_ERROR(Wait(ctx_, timing.settle_ms));
    const auto t_frame = Clock::now();
    const std::string what = "frame " + std::to_string(index + 1) + " (lamp " + lamp.name + ")";
    auto frame = camera_->CaptureFrame(ctx_.config->frame_timeout_ms);
    if (!frame.ok()) {
      Error err = frame.error();
      err.message = what + ": " + err.message;
      return err;
    }
    IMPASTO_RETURN_IF_ERROR(Wait(ctx_, timing.exposure_ms - MsSince(t_frame)));
    if (Status s = ctx_.rig->SetLamp(rig_lamp, false); !s.ok()) {
      return RigError(ctx_, s.error(), "switching lamp " + lamp.name + " off");
    }
    out_.exposures.back().on_ms = MsSince(*lit_since_);
    lit_since_.reset();
    ctx_.progress->current_lamp = -1;
    auto after = ctx_.rig->GetDose(rig_lamp);
    if (before.ok() && after.ok() && after->dose_ms >= before->dose_ms) {
      out_.exposures.back().controller_on_ms = static_cast<double>(after->dose_ms - before->dose_ms);
    }
    IMPASTO_RETURN_IF_ERROR(Check(*frame, false, what, lamp.name));
    out_.frames.push_back({lamp.name, rig_lamp, std::move(frame).value()});
    return OkStatus();
  }

  Status Dark(int index) {
    IMPASTO_RETURN_IF_ERROR(CheckAlive(ctx_));
    const std::string what = "frame " + std::to_string(index + 1) + " (dark)";
    // The dark frame is only dark if the controller agrees that nothing is lit.
    auto status = ctx_.rig->GetStatus();
    if (!status.ok()) return RigError(ctx_, status.error(), "reading the controller before the dark frame");
    if (status->lamp_mask != 0) {
      return MakeError(ErrorCode::kDevice,
                       "lamps still lit before the dark frame (mask " + std::to_string(status->lamp_mask) + ")",
                       ctx_.config->rig);
    }
    auto frame = camera_->CaptureFrame(ctx_.config->frame_timeout_ms);
    if (!frame.ok()) {
      Error err = frame.error();
      err.message = what + ": " + err.message;
      return err;
    }
    IMPASTO_RETURN_IF_ERROR(Check(*frame, true, what, ""));
    out_.dark = std::move(frame).value();
    return OkStatus();
  }

  // After a failure: lamps off, and the lit lamp's time counted up to now.
  void Abandon() {
    if (lit_since_ && !out_.exposures.empty()) out_.exposures.back().on_ms = MsSince(*lit_since_);
    lit_since_.reset();
    (void)LampsOff(ctx_.rig);
    ctx_.progress->current_lamp = -1;
  }

  CaptureResult& result() { return out_; }

 private:
  Status Check(const imaging::ImageU16& frame, bool dark, const std::string& what,
               const std::string& lamp) {
    if (limits_.width_px == 0) limits_.width_px = frame.width(), limits_.height_px = frame.height();
    const FrameStats st = MeasureFrame(frame, limits_);
    out_.frame_log.push_back({{"frame", what}, {"lamp", lamp},
                              {"mean_above_black_fraction", st.mean_above_black_fraction},
                              {"saturated_fraction", st.saturated_fraction}});
    (void)ctx_.journal->Append("frame", out_.frame_log.back());
    return CheckFrame(frame, limits_, dark, what);
  }

  const JobContext& ctx_;
  capture::Camera* camera_;
  FrameLimits limits_;
  CaptureResult out_;
  std::optional<Clock::time_point> lit_since_;
};

FrameLimits LimitsFrom(const DaemonConfig& c, const calib::Bundle& b) {
  FrameLimits l;
  if (!b.white.empty()) l.width_px = b.white.front().width(), l.height_px = b.white.front().height();
  else if (b.dark) l.width_px = b.dark->width(), l.height_px = b.dark->height();
  if (b.white_level) l.white_level = *b.white_level;
  if (b.black_level) l.black_level = *b.black_level;
  l.max_saturated_fraction = c.max_saturated_fraction;
  l.min_signal_fraction = c.min_signal_fraction;
  l.max_dark_fraction = c.max_dark_fraction;
  return l;
}

Result<JobSpec> ReadJob(const ClaimedJob& job) {
  std::ifstream in(job.path, std::ios::binary);
  if (!in) return MakeError(ErrorCode::kNotFound, "cannot read the job file", job.path.string());
  std::stringstream ss;
  ss << in.rdbuf();
  return ParseJob(ss.str(), job.file);
}

Status CaptureAll(const JobContext& ctx, const calib::Bundle& bundle,
                  const std::vector<int>& lamp_index, CaptureResult* out) {
  // Identity again at the start of every job: the controller may have been reflashed or
  // reset since the daemon connected, and a schema mismatch means the wire meanings differ.
  auto id = ctx.rig->Identify();
  if (!id.ok()) return RigError(ctx, id.error(), "identifying the lamp controller");
  if (id->schema_hash != impasto_schema_hash() || id->protocol_version != IMPASTO_PROTOCOL_VERSION) {
    return MakeError(ErrorCode::kProtocol, "controller schema/protocol differs from this build's",
                     ctx.config->rig);
  }
  // Arm it: after a reconnect or an MCU reset the controller refuses to light a lamp until
  // it has seen a heartbeat (firmware/README.md), and the supervisor's next one may be a
  // period away.
  if (auto hb = ctx.rig->Heartbeat(); !hb.ok()) return RigError(ctx, hb.error(), "arming the lamp controller");
  for (int k : lamp_index) {
    if (k >= id->lamp_count) {
      return MakeError(ErrorCode::kOutOfRange,
                       "bundle lamp " + bundle.lamps[static_cast<size_t>(k)].name + " is rig lamp " +
                           std::to_string(k) + " but the controller has " + std::to_string(id->lamp_count),
                       ctx.config->rig);
    }
  }
  IMPASTO_ASSIGN_OR_RETURN(auto camera, MakeCamera(ctx.config->camera));
  IMPASTO_RETURN_IF_ERROR(camera->Open());
  Capture cap(ctx, camera.get(), LimitsFrom(*ctx.config, bundle));
  const auto t0 = Clock::now();
  Status s = OkStatus();
  for (size_t i = 0; i < lamp_index.size() && s.ok(); ++i) {
    s = cap.Lamp(bundle.lamps[static_cast<size_t>(lamp_index[i])], lamp_index[i], static_cast<int>(i));
  }
  if (s.ok()) s = cap.Dark(static_cast<int>(lamp_index.size()));
  if (!s.ok()) cap.Abandon();
  camera->Close();
  *out = std::move(cap.result());
  out->capture_ms = MsSince(t0);
  return s;
}

}  // namespace

Result<std::unique_ptr<capture::Camera>> MakeCamera(const std::string& spec) {
  IMPASTO_RETURN_IF_ERROR(ValidateCameraSpec(spec, "camera"));
  const auto colon = spec.find(':');
  const std::string kind = spec.substr(0, colon), arg = spec.substr(colon + 1);
  if (kind == "sim") return capture::MakeSimCamera(arg);
  if (kind == "v4l2") return capture::MakeV4l2Camera(arg);
  return capture::MakeLibcameraCamera(arg);
}

Status LampsOff(rig::RigClient* rig) {
  Status first = rig->Abort();
  auto st = rig->GetStatus();
  if (!st.ok()) return first.ok() ? Status(st.error()) : first;
  for (int k = 0; k < 16; ++k) {
    if ((st->lamp_mask >> k) & 1u) {
      Status s = rig->SetLamp(k, false);
      if (first.ok() && !s.ok()) first = s;
    }
  }
  return first;
}

JobOutcome RunJob(const ClaimedJob& job, const JobContext& ctx) {
  const auto t0 = Clock::now();
  JobOutcome out;
  out.result = {{"job_file", job.file}, {"started", UtcNow()}};
  auto fail = [&](Error e, CaptureResult* cap) {
    out.ok = false;
    out.error = e;
    out.result["error"] = ErrorJson(e);
    if (cap) out.result["frames"] = cap->frame_log;
    out.result["total_ms"] = MsSince(t0);
    return out;
  };
  auto spec = ReadJob(job);
  if (!spec.ok()) return fail(spec.error(), nullptr);
  out.result["name"] = spec->name;
  auto bundle = calib::LoadBundle(ctx.config->calibration);
  if (!bundle.ok()) return fail(bundle.error(), nullptr);
  out.result["calibration_version"] = bundle->version_id;
  std::vector<int> lamp_index;
  if (spec->lamps.empty()) {
    for (size_t k = 0; k < bundle->lamps.size(); ++k) lamp_index.push_back(static_cast<int>(k));
  }
  for (const std::string& name : spec->lamps) {
    int found = -1;
    for (size_t k = 0; k < bundle->lamps.size(); ++k) {
      if (bundle->lamps[k].name == name) found = static_cast<int>(k);
    }
    if (found < 0) {
      return fail(MakeError(ErrorCode::kNotFound,
                            "lamp \"" + name + "\" is not in calibration " + bundle->version_id,
                            job.file + ": lamps"),
                  nullptr);
    }
    lamp_index.push_back(found);
  }
  ctx.progress->phase = JobPhase::kCapturing;
  (void)ctx.journal->Append("capturing", {{"job", spec->name}, {"lamps", lamp_index.size()}});
  CaptureResult cap;
  Status s = CaptureAll(ctx, *bundle, lamp_index, &cap);
  // The light dose is recorded whether or not the job succeeds: the painting saw the light.
  if (!cap.exposures.empty()) {
    const Status d = AppendDose(ctx.config->output / "dose.jsonl", spec->name, bundle->version_id,
                                cap.exposures);
    if (!d.ok() && s.ok()) s = d;
  }
  nlohmann::json dose = nlohmann::json::array();
  for (const LampExposure& e : cap.exposures) {
    const auto lux_s = LuxSeconds(e);
    dose.push_back({{"lamp", e.lamp}, {"on_ms", e.on_ms},
                    {"lux_s", lux_s ? nlohmann::json(*lux_s) : nlohmann::json()}});
  }
  out.result["dose"] = dose;
  out.result["capture_ms"] = cap.capture_ms;
  if (!s.ok()) return fail(s.error(), &cap);
  out.result["frames"] = cap.frame_log;
  ctx.progress->phase = JobPhase::kProcessing;
  (void)ctx.journal->Append("processing", {{"job", spec->name}});
  s = ProcessCapture(ctx, *spec, *bundle, std::move(cap), &out.result);
  if (!s.ok()) return fail(s.error(), nullptr);
  out.ok = true;
  out.result["total_ms"] = MsSince(t0);
  return out;
}

}  // namespace impasto::daemon
