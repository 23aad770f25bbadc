// RunJob: pre-flight, the capture half (dark frame, lamps, camera, frame checks, frames saved
// as they arrive, dose recorded as it happens) and the job's bookkeeping; the processing
// half is job_process.cpp.
#include "daemon/job_runner.h"

#include <chrono>
#include <fstream>
#include <sstream>
#include <thread>

#include "common/elapsed.h"
#include "daemon/frame_check.h"
#include "daemon/frame_store.h"
#include "daemon/job_steps.h"
#include "daemon/triggered_step.h"
#include "imaging/image_io.h"
#include "io/gpio_lines.h"
#include "protocol/messages.h"
#include "protocol/names.h"

namespace impasto::daemon {
namespace {

using Clock = SteadyClock;

// The pre-flight's message when the controller latched after the job was claimed.
constexpr const char* kNotStartedLatched = "lamp controller is shut down";

// A stop or a lost link ends the capture at the next check, at most 10 ms later.
Status CheckAlive(const JobContext& ctx) {
  if (ctx.progress->cancel.load()) return MakeError(ErrorCode::kInternal, "stopped", "stop request");
  if (!ctx.rig->connected()) {
    return MakeError(ErrorCode::kDevice, "lamp controller link lost", ctx.config->rig);
  }
  return OkStatus();
}

// An open booth door ends a lamp's settle or exposure at once (the loop already darkened the
// lamps); the step is then retaken after the door closes (Capture::Lamp).
Status Wait(const JobContext& ctx, double ms) {
  const auto end = Clock::now() + std::chrono::microseconds(static_cast<int64_t>(ms * 1000.0));
  while (true) {
    IMPASTO_RETURN_IF_ERROR(CheckAlive(ctx));
    if (ctx.progress->door_open.load()) return MakeError(ErrorCode::kDevice, "the booth door opened", "gpio.door");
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
  Capture(const JobContext& ctx, capture::Camera* camera, FrameLimits limits, const JobSpec& spec,
          std::string calibration_version)
      : ctx_(ctx), camera_(camera), limits_(limits), spec_(spec),
        calibration_version_(std::move(calibration_version)),
        job_dir_(ctx.config->output / spec.name) {}

  // One lamp's frame, retaken (up to frame_retries times) when a controller event (an MCU
  // reset, a shutdown, a lost link) or the controller's own dose counter shows that the
  // lamp was not lit for the whole exposure; never filed with a frame taken in the dark.
  //
  // A booth door opened during the step spoils it too (the lamp went dark, room light came
  // in): every lamp off, the exposure closed, and the frame retaken once the door has closed.
  // Door retakes do not count against frame_retries: an opening is a person's act, not a fault.
  Status Lamp(const calib::BundleLamp& lamp, int rig_lamp, int index) {
    for (int attempt = 0;;) {
      IMPASTO_RETURN_IF_ERROR(HoldWhilePaused());  // a pause or an open door holds here, lamps off
      const uint64_t before = ctx_.link ? ctx_.link->disturbances() : 0;
      const uint64_t doors_before = ctx_.progress->door_openings.load();
      std::string invalid;
      Result<imaging::ImageU16> frame = LampOnce(lamp, rig_lamp, index, &invalid);
      const bool door = ctx_.progress->door_openings.load() != doors_before;
      // A failure may be the after-effect of a controller event still on its way to the
      // link's thread (an MCU reset darkens the lamp at once, its STARTING arrives a moment
      // later): give it 100 ms to show before calling the failure the step's own.
      if (!frame.ok() && !door && ctx_.link && ctx_.link->disturbances() == before) {
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
      }
      if (ctx_.link && ctx_.link->disturbances() != before) {
        invalid = "a controller event (reset, shutdown or lost link) during the exposure";
      }
      if (door) invalid = "the booth door opening during the exposure";
      if (invalid.empty()) {
        if (!frame.ok()) return frame.error();
        return Accept(lamp, rig_lamp, index, std::move(frame).value());
      }
      const std::string what = FrameName(index, lamp.name);
      (void)ctx_.journal->Append("frame_invalidated", {{"job", spec_.name}, {"frame", what},
                                                       {"cause", invalid}, {"attempt", attempt + 1}});
      if (door) {
        Abandon();  // lamps off from here too (the loop's request may have raced our lamp-on)
        continue;
      }
      // The spoilt attempt ends here: lamps off and its exposure closed, charged up to now (a
      // retake opens its own; an attempt cut by an MCU reset must not stay open in the ledger).
      Abandon();
      if (attempt++ >= ctx_.config->frame_retries) {
        return MakeError(ErrorCode::kDevice, what + ": invalidated by " + invalid + ", " +
                         std::to_string(attempt) + " time(s); not retaken further", ctx_.config->rig);
      }
      IMPASTO_RETURN_IF_ERROR(Rearm(what));
    }
  }

  // The dark frame: first, before any lamp, so it also proves the camera answers (pre-flight)
  // and is never taken under a lamp a failed switch-off left lit.
  // An open door lets room light in: the dark frame waits for it to close, and one taken
  // while it opened is taken again.
  Status Dark() {
    while (true) {
      IMPASTO_RETURN_IF_ERROR(HoldWhilePaused());
      const uint64_t doors_before = ctx_.progress->door_openings.load();
      Status s = DarkOnce();
      if (ctx_.progress->door_openings.load() == doors_before) return s;
      out_.dark.reset();
      (void)ctx_.journal->Append("frame_invalidated", {{"job", spec_.name}, {"frame", "dark frame"},
                                                       {"cause", "the booth door opening during the exposure"}});
    }
  }

  Status DarkOnce() {
    IMPASTO_RETURN_IF_ERROR(CheckAlive(ctx_));
    const std::string what = "dark frame";
    // The dark frame is only dark if the controller agrees that nothing is lit.
    auto status = ctx_.rig->GetStatus();
    if (!status.ok()) return RigError(ctx_, status.error(), "reading the controller before the dark frame");
    if (status->lamp_mask != 0) {
      return MakeError(ErrorCode::kDevice,
                       "lamps still lit before the dark frame (mask " + std::to_string(status->lamp_mask) + ")",
                       ctx_.config->rig);
    }
    if (Triggered()) return DarkTriggered(what);
    capture::FrameRequest request;
    request.timeout_ms = ctx_.config->frame_timeout_ms;
    request.not_before_us = capture::SteadyNowUs();
    auto frame = camera_->Capture(request);
    if (!frame.ok()) {
      Error err = frame.error();
      err.message = what + ": " + err.message + " (the camera does not answer: no lamp was lit)";
      return err;
    }
    IMPASTO_RETURN_IF_ERROR(Check(frame->image, true, what, ""));
    out_.frame_log.back()["camera"] = FrameMetaJson(frame->meta);
    out_.dark = std::move(frame->image);
    return OkStatus();
  }

  // A resumed job's frame from disk, as if just captured.
  Status Reuse(const SavedFrame& saved, int rig_lamp) {
    auto img = imaging::ReadImageU16(saved.image_path);
    if (!img.ok()) return img.error();
    const std::string what = FrameName(saved.index, saved.lamp) + " (saved)";
    IMPASTO_RETURN_IF_ERROR(Check(*img, false, what, saved.lamp));
    out_.frames.push_back({saved.lamp, rig_lamp, std::move(img).value()});
    if (ctx_.pipeline) IMPASTO_RETURN_IF_ERROR(ctx_.pipeline->Take(saved.index, out_.frames.back()));
    out_.reused.push_back(saved.lamp);
    return OkStatus();
  }

  // After a failure: lamps off, and the lit lamp's time charged up to now.
  void Abandon() {
    if (lit_since_) {
      if (!out_.exposures.empty()) out_.exposures.back().on_ms = MsSince(*lit_since_);
      CloseExposure(MsSince(*lit_since_), std::nullopt);
    }
    lit_since_.reset();
    (void)LampsOff(ctx_.rig);
    ctx_.progress->current_lamp = -1;
  }

  CaptureResult& result() { return out_; }

 private:
  static std::string FrameName(int index, const std::string& lamp) {
    return "frame " + std::to_string(index + 1) + " (lamp " + lamp + ")";
  }

  // On, settle, frame, hold, off.  `*invalid` says why the frame cannot be trusted although
  // nothing failed (the controller counted less light than the host asked for).
  Result<imaging::ImageU16> LampOnce(const calib::BundleLamp& lamp, int rig_lamp, int index,
                                     std::string* invalid) {
    if (Triggered()) return LampTriggered(lamp, rig_lamp, index, invalid);
    IMPASTO_RETURN_IF_ERROR(CheckAlive(ctx_));
    const auto t_step = Clock::now();
    const LampTiming timing = TimingFor(*ctx_.config, lamp.name);
    auto before = ctx_.rig->GetDose(rig_lamp);
    LampExposure e;
    e.lamp = lamp.name;
    e.rig_lamp = rig_lamp;
    e.illuminance_lux = lamp.illuminance_lux;
    // The ledger's "on" record goes down before the lamp is lit: a crash from here on
    // over-counts this exposure, never under-counts it.
    if (ctx_.ledger) {
      auto id = ctx_.ledger->BeginExposure({spec_.name, spec_.artwork, calibration_version_,
                                            lamp.name, rig_lamp, lamp.illuminance_lux});
      if (!id.ok()) return id.error();
      ledger_id_ = *id;
    }
    out_.exposures.push_back(e);
    const auto t_request = Clock::now();
    if (Status s = SwitchOnAfterRest(rig_lamp); !s.ok()) {
      // Refused (a NAK on a live link): the lamp never lit.  Otherwise the command may have
      // reached the controller: the time counts as lit.
      if (ctx_.rig->connected() && s.error().code == ErrorCode::kDevice) {
        CloseExposure(0.0, 0.0);
        out_.exposures.pop_back();
      } else {
        lit_since_ = t_request;
      }
      return RigError(ctx_, s.error(), "switching lamp " + lamp.name + " on");
    }
    lit_since_ = Clock::now();
    // The fresh-frame contract (capture.h): the frame's exposure starts after the lamp was
    // acknowledged on and settled, so a buffer exposed under the previous lamp is discarded.
    const int64_t lamp_on_host_us = capture::SteadyNowUs();
    const int64_t not_before_us = lamp_on_host_us + int64_t{timing.settle_ms} * 1000;
    ctx_.progress->current_lamp = rig_lamp;
    (void)ctx_.journal->Append("lamp_on", {{"job", spec_.name}, {"lamp", lamp.name}, {"rig_lamp", rig_lamp}});
    IMPASTO_RETURN_IF_ERROR(Wait(ctx_, timing.settle_ms));
    // The lit lamp must draw current: none means a blown lamp or a dead current sensor, and
    // with a dead sensor the controller's stuck-lamp guard is blind (firmware/README.md).
    // 50 mA is the firmware's own "current low" figure.
    std::optional<uint16_t> current_ma;
    if (auto st = ctx_.rig->GetStatus(); st.ok()) {
      // Only a lamp the controller says is lit can be judged by its current: one it has put
      // out (a reset, a latch, a lost heartbeat) reads 0 mA without being blown, and that
      // exposure is spoilt, not failed: retaken like any controller event.
      if ((st->lamp_mask & (1u << rig_lamp)) == 0 || st->state == IMPASTO_STATE_SHUTDOWN) {
        *invalid = "the controller reports lamp " + lamp.name + " dark during its exposure (" +
                   std::string(impasto_state_name(st->state)) + ")";
        return MakeError(ErrorCode::kDevice, *invalid, ctx_.config->rig);
      }
      current_ma = st->lamp_current_ma;
    }
    if (current_ma && *current_ma < 50) {
      return MakeError(ErrorCode::kDevice,
                       "lamp " + lamp.name + " is lit but the controller reads " +
                           std::to_string(*current_ma) +
                           " mA: a blown lamp or a dead current sensor (which blinds the stuck-lamp guard)",
                       ctx_.config->rig);
    }
    // Outside the lamp's band (a failing lamp, a wrong one fitted): the frame is taken, the
    // lamp switched off and dosed as usual, and the step retaken.
    if (const CurrentBand band = CurrentBandFor(*ctx_.config, lamp.name);
        current_ma && (*current_ma < band.min_ma || *current_ma > band.max_ma)) {
      *invalid = "lamp " + lamp.name + " drew " + std::to_string(*current_ma) + " mA, band " +
                 std::to_string(band.min_ma) + ".." + std::to_string(band.max_ma) + " mA (lamp_current_ma)";
    }
    const auto t_frame = Clock::now();
    const std::string what = FrameName(index, lamp.name);
    capture::FrameRequest request;
    request.timeout_ms = ctx_.config->frame_timeout_ms;
    request.not_before_us = not_before_us;
    auto frame = camera_->Capture(request);
    if (!frame.ok()) {
      // A controller that vanished is the cause to report, not the frame it took with it.
      IMPASTO_RETURN_IF_ERROR(CheckAlive(ctx_));
      Error err = frame.error();
      err.message = what + ": " + err.message;
      return err;
    }
    IMPASTO_RETURN_IF_ERROR(Wait(ctx_, timing.exposure_ms - MsSince(t_frame)));
    if (Status s = ctx_.rig->SetLamp(rig_lamp, false); !s.ok()) {
      return RigError(ctx_, s.error(), "switching lamp " + lamp.name + " off");
    }
    const double on_ms = MsSince(*lit_since_);
    lit_since_.reset();
    ctx_.progress->current_lamp = -1;
    out_.exposures.back().on_ms = on_ms;
    auto after = ctx_.rig->GetDose(rig_lamp);
    std::optional<double> controller_ms;
    if (before.ok() && after.ok() && after->dose_ms >= before->dose_ms) {
      controller_ms = static_cast<double>(after->dose_ms - before->dose_ms);
      out_.exposures.back().controller_on_ms = controller_ms;
    }
    CloseExposure(on_ms, controller_ms);
    // The controller's own count of the light against the host's: a lamp that went dark
    // during the exposure (an MCU reset, a power cut to the lamps) shows here even when its
    // event was lost.  Slack: both sides time stamp at their command, a round trip apart.
    const double wanted_ms = timing.settle_ms + timing.exposure_ms;
    if (invalid->empty() && controller_ms && *controller_ms + 30.0 < 0.9 * wanted_ms) {
      *invalid = "the controller counted " + std::to_string(static_cast<int>(*controller_ms)) +
                 " ms of light where " + std::to_string(static_cast<int>(wanted_ms)) + " ms were asked";
    }
    frame_meta_ = {{"t_on", UtcNow()}, {"on_ms", on_ms},
                   {"controller_on_ms", controller_ms ? nlohmann::json(*controller_ms) : nlohmann::json()},
                   {"settle_ms", timing.settle_ms}, {"exposure_ms", timing.exposure_ms},
                   {"calibration_version", calibration_version_}, {"mode", "host"},
                   {"lamp_on_host_us", lamp_on_host_us}, {"not_before_us", not_before_us},
                   {"lamp_current_ma", current_ma ? nlohmann::json(*current_ma) : nlohmann::json()},
                   {"step_ms", MsSince(t_step)}, {"camera", FrameMetaJson(frame->meta)}};
    return std::move(frame->image);
  }

  bool Triggered() const { return ctx_.config->camera_trigger == CameraTrigger::kController; }

  // A hardware-timed step's request: the lamp's settle, the trigger pulse and X-sync window.
  TriggeredStepRequest StepRequest(int settle_ms) const {
    TriggeredStepRequest q;
    q.settle_ms = settle_ms;
    q.trigger_pulse_us = ctx_.config->trigger_pulse_us;
    q.xsync_timeout_ms = ctx_.config->xsync_timeout_ms;
    q.frame_timeout_ms = ctx_.config->frame_timeout_ms;
    return q;
  }

  // What ends a hardware-timed step's wait early: a stop, a lost link, an opened door.
  Status StepAlive() const {
    IMPASTO_RETURN_IF_ERROR(CheckAlive(ctx_));
    if (ctx_.progress->door_open.load()) return MakeError(ErrorCode::kDevice, "the booth door opened", "gpio.door");
    return OkStatus();
  }

  // LampOnce with camera_trigger "controller" (triggered_step.h): the controller times lamp,
  // settle, trigger and X-sync; the dose record opens before RUN_SEQUENCE and closes with the
  // controller's own on-time.  `*invalid`: STEP_DONE or the camera spoilt the frame.
  Result<imaging::ImageU16> LampTriggered(const calib::BundleLamp& lamp, int rig_lamp, int index,
                                          std::string* invalid) {
    IMPASTO_RETURN_IF_ERROR(CheckAlive(ctx_));
    const std::string what = FrameName(index, lamp.name);
    const LampTiming timing = TimingFor(*ctx_.config, lamp.name);
    TriggeredStepRequest q = StepRequest(timing.settle_ms);
    q.lamp_mask = static_cast<uint16_t>(1u << rig_lamp);
    q.lamp = lamp.name;
    q.band = CurrentBandFor(*ctx_.config, lamp.name);
    auto before_run = [&]() -> Status {
      // The ledger's "on" record before the lamp can light, as in LampOnce.
      if (ctx_.ledger) {
        auto id = ctx_.ledger->BeginExposure({spec_.name, spec_.artwork, calibration_version_,
                                              lamp.name, rig_lamp, lamp.illuminance_lux});
        if (!id.ok()) return id.error();
        ledger_id_ = *id;
      }
      LampExposure e;
      e.lamp = lamp.name;
      e.rig_lamp = rig_lamp;
      e.illuminance_lux = lamp.illuminance_lux;
      out_.exposures.push_back(e);
      lit_since_ = Clock::now();
      ctx_.progress->current_lamp = rig_lamp;
      (void)ctx_.journal->Append("lamp_on", {{"job", spec_.name}, {"lamp", lamp.name}, {"rig_lamp", rig_lamp},
                                             {"mode", "controller"}});
      return OkStatus();
    };
    auto step = RunTriggeredStep(q, ctx_.rig, ctx_.link, camera_, before_run, [this] { return StepAlive(); });
    ctx_.progress->current_lamp = -1;
    if (!step.ok()) {
      // RunTriggeredStep darkened the step; charge what may have been lit up to now.
      if (lit_since_) {
        out_.exposures.back().on_ms = MsSince(*lit_since_);
        CloseExposure(MsSince(*lit_since_), std::nullopt);
        lit_since_.reset();
      }
      if (!ctx_.rig->connected()) return RigError(ctx_, step.error(), what);
      Error e = step.error();
      e.message = what + ": " + e.message;
      return e;
    }
    lit_since_.reset();
    out_.exposures.back().on_ms = step->host_on_ms;
    out_.exposures.back().controller_on_ms = step->controller_on_ms;
    CloseExposure(step->host_on_ms, step->controller_on_ms);
    frame_meta_ = {{"t_on", UtcNow()}, {"on_ms", step->host_on_ms}, {"settle_ms", timing.settle_ms},
                   {"trigger_pulse_us", q.trigger_pulse_us}, {"xsync_timeout_ms", q.xsync_timeout_ms},
                   {"calibration_version", calibration_version_}};
    frame_meta_.update(step->Json());
    if (!step->invalid.empty()) {
      *invalid = step->invalid;
      return MakeError(ErrorCode::kDevice, what + ": " + step->invalid, ctx_.config->rig);
    }
    return std::move(step->frame->image);
  }

  // The dark frame with camera_trigger "controller": a step with no lamp, so the camera is
  // triggered as for every other frame; retaken like a lamp step when its X-sync fails.
  Status DarkTriggered(const std::string& what) {
    const TriggeredStepRequest q = StepRequest(ctx_.config->default_timing.settle_ms);
    for (int attempt = 0;;) {
      auto step = RunTriggeredStep(q, ctx_.rig, ctx_.link, camera_, [] { return OkStatus(); },
                                   [this] { return StepAlive(); });
      if (!step.ok()) {
        Error e = step.error();
        e.message = what + ": " + e.message + " (no lamp was lit)";
        return e;
      }
      if (step->invalid.empty()) {
        IMPASTO_RETURN_IF_ERROR(Check(step->frame->image, true, what, ""));
        out_.frame_log.back().update(step->Json());
        out_.dark = std::move(step->frame->image);
        return OkStatus();
      }
      (void)ctx_.journal->Append("frame_invalidated", {{"job", spec_.name}, {"frame", what},
                                                       {"cause", step->invalid}, {"attempt", attempt + 1}});
      if (attempt++ >= ctx_.config->frame_retries) {
        return MakeError(ErrorCode::kDevice, what + ": invalidated by " + step->invalid + ", " +
                         std::to_string(attempt) + " time(s); not retaken further", ctx_.config->rig);
      }
      IMPASTO_RETURN_IF_ERROR(Rearm(what));
    }
  }

  // A pause (the panel's) takes effect between steps: every lamp is off here, and the job
  // holds until resumed or stopped.  The controller stays armed (the loop keeps vouching).
  // An open booth door holds the same way, for at most gpio.door.open_limit_s from its
  // opening; past that the job fails naming the door.
  Status HoldWhilePaused() {
    auto holding = [this] { return ctx_.progress->pause.load() || ctx_.progress->door_open.load(); };
    if (!holding()) return OkStatus();
    (void)ctx_.journal->Append("paused", {{"job", spec_.name},
                                          {"cause", ctx_.progress->door_open.load() ? "door open" : "pause"}});
    ctx_.progress->held = true;
    Status s = OkStatus();
    while (holding() && s.ok()) {
      s = CheckAlive(ctx_);
      if (s.ok()) s = DoorWithinLimit();
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    ctx_.progress->held = false;
    IMPASTO_RETURN_IF_ERROR(s);
    (void)ctx_.journal->Append("resumed", {{"job", spec_.name}});
    return OkStatus();
  }

  Status DoorWithinLimit() const {
    const std::optional<GpioConfig>& g = ctx_.config->gpio;
    if (!g || !g->door || !ctx_.progress->door_open.load()) return OkStatus();
    const int64_t open_ms = io::MonotonicUs() / 1000 - ctx_.progress->door_opened_ms.load();
    if (open_ms <= int64_t{g->door_open_limit_s} * 1000) return OkStatus();
    return MakeError(ErrorCode::kTimeout,
                     "the booth door stayed open for more than " + std::to_string(g->door_open_limit_s) +
                         " s (gpio.door.open_limit_s) during the capture; every lamp was off",
                     "gpio.door (" + g->door->chip + " line " + std::to_string(g->door->line) + ")");
  }

  // Checks a good frame, keeps it and writes it to the job's folder at once.
  Status Accept(const calib::BundleLamp& lamp, int rig_lamp, int index, imaging::ImageU16 frame) {
    const std::string what = FrameName(index, lamp.name);
    IMPASTO_RETURN_IF_ERROR(Check(frame, false, what, lamp.name));
    nlohmann::json meta = frame_meta_;
    meta["stats"] = out_.frame_log.back();
    // The job's frame log carries what the camera and the controller said about the frame.
    for (const char* key : {"mode", "step_ms", "lamp_on_host_us", "not_before_us", "lamp_current_ma",
                            "controller_on_ms", "step_done", "camera", "trigger_to_exposure_us"}) {
      if (frame_meta_.contains(key)) out_.frame_log.back()[key] = frame_meta_[key];
    }
    IMPASTO_RETURN_IF_ERROR(SaveFrame(job_dir_, lamp.name, rig_lamp, index, frame, meta));
    (void)ctx_.journal->Append("frame_saved", {{"job", spec_.name}, {"frame", what},
                                               {"dir", FramesDir(job_dir_).string()}});
    out_.frames.push_back({lamp.name, rig_lamp, std::move(frame)});
    if (ctx_.pipeline) IMPASTO_RETURN_IF_ERROR(ctx_.pipeline->Take(index, out_.frames.back()));
    ctx_.progress->lamps_done++;
    return OkStatus();
  }

  // After an invalidated step: a latched controller cannot be cleared by the daemon (a
  // person must look); otherwise re-arm and retake.
  // SET_LAMP on, waiting out the lamp's minimum off-time when the controller says it is still
  // resting (a retake right after an MCU reset or a spoilt attempt): the firmware's rule, not
  // a fault.  At most 5 s, beyond any rest a booth configures (FW_MIN_OFF_FLOOR_MS is 200 ms).
  Status SwitchOnAfterRest(int rig_lamp) {
    const std::string resting = impasto_nak_reason_name(IMPASTO_NAK_LAMP_RESTING);
    const auto give_up = Clock::now() + std::chrono::seconds(5);
    while (true) {
      Status s = ctx_.rig->SetLamp(rig_lamp, true);
      if (s.ok() || s.error().message.find(resting) == std::string::npos || Clock::now() >= give_up) {
        return s;
      }
      IMPASTO_RETURN_IF_ERROR(Wait(ctx_, 50.0));
    }
  }

  Status Rearm(const std::string& what) {
    auto st = ctx_.rig->GetStatus();
    if (!st.ok()) return RigError(ctx_, st.error(), "reading the controller after " + what);
    if (st->state == IMPASTO_STATE_SHUTDOWN) {
      return MakeError(ErrorCode::kDevice,
                       what + ": the controller shut down during it (" +
                           std::string(impasto_shutdown_reason_name(st->shutdown_reason)) + ")",
                       ctx_.config->rig);
    }
    if (auto hb = ctx_.rig->Heartbeat(); !hb.ok()) return RigError(ctx_, hb.error(), "re-arming the controller");
    return OkStatus();
  }

  void CloseExposure(double on_ms, std::optional<double> controller_ms) {
    if (!ctx_.ledger || ledger_id_ == 0) return;
    const Status s = ctx_.ledger->EndExposure(ledger_id_, on_ms, controller_ms);
    if (!s.ok()) (void)ctx_.journal->Append("dose_error", {{"error", ErrorJson(s.error())}});
    ledger_id_ = 0;
  }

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
  const JobSpec& spec_;
  std::string calibration_version_;
  std::filesystem::path job_dir_;
  CaptureResult out_;
  std::optional<Clock::time_point> lit_since_;
  uint64_t ledger_id_ = 0;
  nlohmann::json frame_meta_;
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

// Bytes a job will write: each frame as an uncompressed 16-bit RGB TIFF (the zip-compressed
// files are smaller: this bounds them), the archive at about 40 B per pixel (normals, three
// coefficients, varnish, confidence and flags in 32-bit float, before compression) and an
// 8-bit preview.
uint64_t BytesNeeded(int width, int height, size_t frames, bool preview) {
  const uint64_t px = static_cast<uint64_t>(width) * static_cast<uint64_t>(height);
  return px * 6 * frames + px * 40 + (preview ? px * 3 : 0);
}

// Everything that can be checked before light reaches the painting (pre-flight): free space
// for every output, the artwork's dose budget, the controller armed and not latched.  The
// camera is proven by the dark frame, taken next, still before any lamp.
Status Preflight(const JobContext& ctx, const JobSpec& spec, const calib::Bundle& bundle,
                 const std::vector<int>& lamp_index, size_t frames_to_take) {
  int w = 0, h = 0;
  if (!bundle.white.empty()) w = bundle.white.front().width(), h = bundle.white.front().height();
  else if (bundle.dark) w = bundle.dark->width(), h = bundle.dark->height();
  std::error_code ec;
  const std::filesystem::space_info space = std::filesystem::space(ctx.config->output, ec);
  if (ec) return MakeError(ErrorCode::kIo, "cannot read the free space: " + ec.message(), ctx.config->output.string());
  const uint64_t need = BytesNeeded(w, h, frames_to_take + 1, spec.preview) +
                        static_cast<uint64_t>(ctx.config->min_free_mb * 1024.0 * 1024.0);
  if (space.available < need) {
    return MakeError(ErrorCode::kIo,
                     "not enough free space for the job's outputs: " +
                         std::to_string(space.available / (1024 * 1024)) + " MB free, " +
                         std::to_string(need / (1024 * 1024)) + " MB needed (frames, archive, preview and the " +
                         std::to_string(static_cast<int>(ctx.config->min_free_mb)) + " MB margin); no lamp was lit",
                     ctx.config->output.string());
  }
  // The artwork's budget: what this job would add at most (every lamp for its settle and
  // exposure, at the bundle's illuminance) on top of what the ledger already holds.
  // The real on-time runs a little past settle + exposure (two command round trips and the
  // camera's delivery): 10 % and 100 ms per lamp on top keep the plan an upper bound.
  const std::optional<double> budget = ctx.config->BudgetLuxH(spec.artwork);
  double planned_lux_s = 0.0;
  for (size_t i = 0; i < lamp_index.size(); ++i) {
    const calib::BundleLamp& lamp = bundle.lamps[static_cast<size_t>(lamp_index[i])];
    if (!lamp.illuminance_lux) {
      if (!budget) continue;
      return MakeError(ErrorCode::kInvalidArgument,
                       "artwork \"" + spec.artwork + "\" has a dose budget but calibration " + bundle.version_id +
                           " gives no illuminance for lamp " + lamp.name + ": its dose cannot be counted; no lamp was lit",
                       ctx.config->calibration.string());
    }
    const LampTiming t = TimingFor(*ctx.config, lamp.name);
    planned_lux_s += *lamp.illuminance_lux * ((t.settle_ms + t.exposure_ms) * 1.1 + 100.0) / 1000.0;
  }
  if (ctx.ledger) {
    IMPASTO_RETURN_IF_ERROR(ctx.ledger->CheckBudget(spec.artwork, planned_lux_s, budget));
  }
  auto st = ctx.rig->GetStatus();
  if (!st.ok()) return RigError(ctx, st.error(), "reading the controller before the job");
  if (st->state == IMPASTO_STATE_SHUTDOWN) {
    return MakeError(ErrorCode::kDevice,
                     std::string(kNotStartedLatched) + ": " +
                         impasto_shutdown_reason_name(st->shutdown_reason) + "; no lamp was lit",
                     ctx.config->rig);
  }
  return OkStatus();
}

Status CaptureAll(const JobContext& ctx, const JobSpec& spec, const calib::Bundle& bundle,
                  const std::vector<int>& lamp_index, CaptureResult* out) {
  // Identity again at the start of every job: the controller may have been reflashed or
  // reset since the daemon connected, and a schema mismatch means the wire meanings differ.
  auto id = ctx.rig->Identify();
  if (!id.ok()) return RigError(ctx, id.error(), "identifying the lamp controller");
  if (id->schema_hash != impasto_schema_hash() || id->protocol_version != IMPASTO_PROTOCOL_VERSION) {
    return MakeError(ErrorCode::kProtocol, "controller schema/protocol differs from this build's",
                     ctx.config->rig);
  }
  // Arm it: after a reconnect, an MCU reset or a new session the controller refuses to light
  // a lamp until it has seen a heartbeat (firmware/README.md).
  if (auto hb = ctx.rig->Heartbeat(); !hb.ok()) return RigError(ctx, hb.error(), "arming the lamp controller");
  for (int k : lamp_index) {
    if (k >= id->lamp_count) {
      return MakeError(ErrorCode::kOutOfRange,
                       "bundle lamp " + bundle.lamps[static_cast<size_t>(k)].name + " is rig lamp " +
                           std::to_string(k) + " but the controller has " + std::to_string(id->lamp_count),
                       ctx.config->rig);
    }
  }
  // A resumed job keeps the frames it already has (same lamp at the same position).
  std::vector<std::optional<SavedFrame>> saved(lamp_index.size());
  if (spec.resume) {
    IMPASTO_ASSIGN_OR_RETURN(auto frames, ListSavedFrames(ctx.config->output / spec.name));
    for (SavedFrame& f : frames) {
      if (f.index < 0 || static_cast<size_t>(f.index) >= lamp_index.size()) continue;
      if (bundle.lamps[static_cast<size_t>(lamp_index[static_cast<size_t>(f.index)])].name != f.lamp) continue;
      if (f.meta.value("calibration_version", bundle.version_id) != bundle.version_id) continue;
      saved[static_cast<size_t>(f.index)] = std::move(f);
    }
  }
  size_t to_take = 0;
  for (const auto& f : saved) to_take += f ? 0 : 1;
  ctx.progress->lamps_total = static_cast<int>(lamp_index.size());
  ctx.progress->lamps_done = static_cast<int>(lamp_index.size() - to_take);
  IMPASTO_RETURN_IF_ERROR(Preflight(ctx, spec, bundle, lamp_index, to_take));
  IMPASTO_ASSIGN_OR_RETURN(auto camera, MakeCamera(ctx.config->camera));
  IMPASTO_RETURN_IF_ERROR(camera->Open());
  Capture cap(ctx, camera.get(), LimitsFrom(*ctx.config, bundle), spec, bundle.version_id);
  const auto t0 = Clock::now();
  Status s = cap.Dark();
  for (size_t i = 0; i < lamp_index.size() && s.ok(); ++i) {
    const int k = lamp_index[i];
    if (saved[i]) s = cap.Reuse(*saved[i], k);
    else s = cap.Lamp(bundle.lamps[static_cast<size_t>(k)], k, static_cast<int>(i));
  }
  if (!s.ok()) cap.Abandon();
  camera->Close();
  *out = std::move(cap.result());
  out->capture_ms = MsSince(t0);
  return s;
}

}  // namespace

Result<JobSpec> ReadJobFile(const std::filesystem::path& path, const std::string& where) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return MakeError(ErrorCode::kNotFound, "cannot read the job file", path.string());
  std::stringstream ss;
  ss << in.rdbuf();
  return ParseJob(ss.str(), where);
}

Result<std::unique_ptr<capture::Camera>> MakeCamera(const std::string& spec) {
  IMPASTO_RETURN_IF_ERROR(ValidateCameraSpec(spec, "camera"));
  const auto colon = spec.find(':');
  const std::string kind = spec.substr(0, colon), arg = spec.substr(colon + 1);
  if (kind == "sim") return capture::MakeSimCamera(arg);
  if (kind == "v4l2") return capture::MakeV4l2Camera(arg);
  return capture::MakeLibcameraCamera(arg);
}

JobOutcome CaptureJob(const ClaimedJob& job, const JobContext& ctx) {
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
  auto spec = ReadJobFile(job.path, job.file);
  if (!spec.ok()) return fail(spec.error(), nullptr);
  out.result["name"] = spec->name;
  out.result["artwork"] = spec->artwork;
  if (spec->resume) out.result["resumed"] = true;
  auto loaded = calib::LoadBundle(ctx.config->calibration);
  if (!loaded.ok()) return fail(loaded.error(), nullptr);
  // On the heap: the job's FramePipeline borrows it until the job's processing ends.
  auto bundle = std::make_unique<calib::Bundle>(std::move(loaded).value());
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
  auto pipeline = std::make_unique<FramePipeline>(*bundle, lamp_index, "impastod job " + spec->name);
  JobContext capture_ctx = ctx;
  capture_ctx.pipeline = pipeline.get();
  Status s = CaptureAll(capture_ctx, *spec, *bundle, lamp_index, &cap);
  if (!s.ok() && cap.exposures.empty() && s.error().message.rfind(kNotStartedLatched, 0) == 0) {
    out.requeue = true;  // nothing was lit: not this job's failure
    return fail(s.error(), nullptr);
  }
  // The light dose went to the ledger as it happened (an "on" record before each lamp lit);
  // the result repeats this job's share.
  nlohmann::json dose = nlohmann::json::array();
  for (const LampExposure& e : cap.exposures) {
    const auto lux_s = LuxSeconds(e);
    dose.push_back({{"lamp", e.lamp}, {"on_ms", e.on_ms},
                    {"lux_s", lux_s ? nlohmann::json(*lux_s) : nlohmann::json()}});
  }
  out.result["dose"] = dose;
  if (!cap.reused.empty()) out.result["frames_reused"] = cap.reused;
  out.result["capture_ms"] = cap.capture_ms;
  if (!s.ok()) return fail(s.error(), &cap);
  out.result["frames"] = cap.frame_log;
  // Every frame is in: ProcessJob finishes the job, on the daemon's processing worker.
  auto captured = std::make_shared<CapturedJob>();
  captured->spec = std::move(*spec);
  captured->bundle = std::move(bundle);
  captured->pipeline = std::move(pipeline);
  captured->capture = std::move(cap);
  captured->result = out.result;
  captured->started = t0;
  captured->captured = Clock::now();
  out.captured = std::move(captured);
  return out;
}

}  // namespace impasto::daemon
