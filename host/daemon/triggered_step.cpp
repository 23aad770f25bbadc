#include "daemon/triggered_step.h"

#include <atomic>
#include <chrono>
#include <mutex>
#include <thread>

#include "common/elapsed.h"
#include "daemon/frame_store.h"
#include "protocol/messages.h"

namespace impasto::daemon {
namespace {

using std::chrono::milliseconds;

// The firmware's CURRENT_LOW figure (sequencer.c): under this a lit lamp draws nothing.
constexpr uint16_t kNoCurrentMa = 50;
// STEP_DONE's wait beyond the step's own length: the lamp's minimum off-time (200 ms, which
// may delay lamp-on), the link's retransmits and a loaded host.
constexpr int kStepDoneSlackMs = 2000;

// Capture() on a thread of its own, started before RUN_SEQUENCE so the camera is waiting when
// the edge comes.  The destructor joins: the camera is borrowed for this step only.
class ArmedCapture {
 public:
  ArmedCapture(capture::Camera* camera, capture::FrameRequest request)
      : thread_([this, camera, request] {
          entered_ = true;
          Result<capture::Frame> frame = camera->Capture(request);
          std::lock_guard<std::mutex> lock(mu_);
          result_.emplace(std::move(frame));
        }) {}
  ~ArmedCapture() {
    if (thread_.joinable()) thread_.join();
  }
  ArmedCapture(const ArmedCapture&) = delete;
  ArmedCapture& operator=(const ArmedCapture&) = delete;

  // Until the thread is inside Capture(), at most `timeout` (a thread start takes µs; the
  // bound is for a machine that is swapping).
  bool WaitEntered(milliseconds timeout) {
    const auto end = SteadyClock::now() + timeout;
    while (!entered_) {
      if (SteadyClock::now() >= end) return false;
      std::this_thread::sleep_for(std::chrono::microseconds(100));
    }
    return true;
  }
  Result<capture::Frame> Take() {
    thread_.join();
    std::lock_guard<std::mutex> lock(mu_);
    return std::move(*result_);
  }

 private:
  std::atomic<bool> entered_{false};
  std::mutex mu_;
  std::optional<Result<capture::Frame>> result_;
  std::thread thread_;  // last: started once the members above exist
};

// The worker's view of the sequencer's events: through the link's thread when there is one
// (it drains the client's queue), else from the client directly.
std::optional<rig::RigEvent> WaitStepDone(rig::RigClient* rig, RigLink* link, SteadyClock::time_point deadline,
                                          const std::function<Status()>& alive, Status* failure) {
  while (SteadyClock::now() < deadline) {
    if (Status s = alive(); !s.ok()) {
      *failure = s;
      return std::nullopt;
    }
    std::optional<rig::RigEvent> e = link ? link->WaitStepEvent(milliseconds(10)) : rig->WaitEvent(milliseconds(10));
    if (e && e->kind == rig::RigEvent::Kind::kStepDone) return e;
  }
  return std::nullopt;
}

std::optional<int64_t> HostUs(const rig::RigClient* rig, uint32_t ticks) {
  if (ticks == 0) return std::nullopt;  // STEP_DONE's "did not happen"
  return rig->McuToHostUs(ticks);
}

nlohmann::json OrNull(const std::optional<int64_t>& v) { return v ? nlohmann::json(*v) : nlohmann::json(); }

// Why a finished step's X-sync cannot vouch for the exposure, "" when it can.
std::string XsyncProblem(uint8_t flags, int xsync_timeout_ms) {
  const std::string window = std::to_string(xsync_timeout_ms) + " ms of the trigger (xsync_timeout_ms)";
  if (flags & IMPASTO_STEP_XSYNC_STUCK) return "an X-sync contact already closed at the trigger (stuck or shorted)";
  if (flags & IMPASTO_STEP_XSYNC_TIMEOUT) return "no X-sync from the camera within " + window;
  if (flags & IMPASTO_STEP_XSYNC_NO_RELEASE) return "an X-sync contact that never released within " + window;
  return "";
}

// The step's outcome once STEP_DONE and the frame are in: "" or why to retake; an Error only
// for what a retake cannot cure.
Status Judge(const TriggeredStepRequest& q, TriggeredStepResult* r, Result<capture::Frame> frame) {
  const impasto_msg_step_done& s = r->step_done.step;
  if (s.lamp_mask != q.lamp_mask) {
    r->invalid = "the controller ran lamp mask " + std::to_string(s.lamp_mask) + " where " +
                 std::to_string(q.lamp_mask) + " was loaded";
    return OkStatus();
  }
  r->invalid = XsyncProblem(s.flags, q.xsync_timeout_ms);
  if (r->invalid.empty() && q.lamp_mask != 0) {
    if (s.lamp_current_ma < kNoCurrentMa) {
      return MakeError(ErrorCode::kDevice,
                       "lamp " + q.lamp + " is lit but the controller read " + std::to_string(s.lamp_current_ma) +
                           " mA at its trigger: a blown lamp or a dead current sensor (which blinds the "
                           "stuck-lamp guard)",
                       "lamp_current_ma");
    }
    if (s.lamp_current_ma < q.band.min_ma || s.lamp_current_ma > q.band.max_ma) {
      r->invalid = "lamp " + q.lamp + " drew " + std::to_string(s.lamp_current_ma) + " mA, band " +
                   std::to_string(q.band.min_ma) + ".." + std::to_string(q.band.max_ma) + " mA (lamp_current_ma)";
    }
  }
  if (frame.ok()) {
    r->frame = std::move(frame).value();
    return OkStatus();
  }
  if (frame.error().code != ErrorCode::kTimeout) return frame.error();
  if (r->invalid.empty()) r->invalid = "no frame from the camera for the trigger (" + frame.error().ToString() + ")";
  return OkStatus();
}

}  // namespace

nlohmann::json StepFlagNames(uint8_t flags) {
  static const std::pair<uint8_t, const char*> kNames[] = {
      {IMPASTO_STEP_XSYNC_TIMEOUT, "xsync_timeout"}, {IMPASTO_STEP_CURRENT_LOW, "current_low"},
      {IMPASTO_STEP_XSYNC_STUCK, "xsync_stuck"},     {IMPASTO_STEP_XSYNC_NO_RELEASE, "xsync_no_release"},
      {IMPASTO_STEP_LAMP_DELAYED, "lamp_delayed"}};
  nlohmann::json names = nlohmann::json::array();
  for (const auto& [bit, name] : kNames) {
    if (flags & bit) names.push_back(name);
  }
  return names;
}

nlohmann::json TriggeredStepResult::Json() const {
  nlohmann::json j = {{"mode", "controller"}, {"host_on_ms", host_on_ms}, {"step_ms", step_ms},
                      {"controller_on_ms", controller_on_ms ? nlohmann::json(*controller_on_ms) : nlohmann::json()}};
  if (got_step_done) {
    const impasto_msg_step_done& s = step_done.step;
    j["step_done"] = {{"lamp_mask", s.lamp_mask},
                      {"lamp_on_host_us", OrNull(lamp_on_host_us)},
                      {"trigger_host_us", OrNull(step_done.trigger_host_us)},
                      {"xsync_host_us", OrNull(step_done.xsync_host_us)},
                      {"xsync_release_host_us", OrNull(xsync_release_host_us)},
                      {"lamp_off_host_us", OrNull(lamp_off_host_us)},
                      {"lamp_current_ma", s.lamp_current_ma},
                      {"flags", StepFlagNames(s.flags)},
                      {"trigger_to_xsync_us",
                       s.xsync_ticks != 0 ? nlohmann::json(static_cast<int32_t>(s.xsync_ticks - s.trigger_ticks))
                                          : nlohmann::json()}};
  }
  if (frame) {
    j["camera"] = FrameMetaJson(frame->meta);
    // The camera's own account of when it exposed, against the controller's trigger edge:
    // recorded, not judged (the clock sync's uncertainty is of the same order as a real
    // camera's trigger latency).
    if (got_step_done && step_done.trigger_host_us && frame->meta.exposure_start_us >= 0) {
      j["trigger_to_exposure_us"] = frame->meta.exposure_start_us - *step_done.trigger_host_us;
    }
  }
  return j;
}

Result<TriggeredStepResult> RunTriggeredStep(const TriggeredStepRequest& q, rig::RigClient* rig, RigLink* link,
                                             capture::Camera* camera, const std::function<Status()>& before_run,
                                             const std::function<Status()>& alive) {
  const auto t0 = SteadyClock::now();
  rig::SequenceStep step;
  step.lamp_mask = q.lamp_mask;
  step.settle_ms = static_cast<uint16_t>(q.settle_ms);
  step.trigger_pulse_us = static_cast<uint32_t>(q.trigger_pulse_us);
  step.exposure_timeout_ms = static_cast<uint16_t>(q.xsync_timeout_ms);
  IMPASTO_RETURN_IF_ERROR(rig->LoadSequence({step}));
  if (link) link->BeginSequence();
  struct EndSequence {
    RigLink* link;
    ~EndSequence() {
      if (link) link->EndSequence();
    }
  } end_sequence{link};
  const int step_ms = q.settle_ms + q.trigger_pulse_us / 1000 + q.xsync_timeout_ms;
  capture::FrameRequest fr;
  fr.timeout_ms = step_ms + q.frame_timeout_ms;
  fr.not_before_us = rig::HostNowUs();
  ArmedCapture armed(camera, fr);
  (void)armed.WaitEntered(milliseconds(2000));  // not entered: the camera may miss the edge (retaken)
  IMPASTO_RETURN_IF_ERROR(before_run());
  const auto t_run = SteadyClock::now();
  // From here the step may be lit: a failure darkens it at once, before the camera thread is
  // joined (which waits out the camera's timeout).
  auto darken = [&](const Status& s) -> Error {
    (void)LampsOff(rig);
    return s.error();
  };
  if (Status s = rig->RunSequence(1); !s.ok()) return darken(s);
  TriggeredStepResult r;
  Status failure = OkStatus();
  std::optional<rig::RigEvent> done =
      WaitStepDone(rig, link, t_run + milliseconds(step_ms + kStepDoneSlackMs), alive, &failure);
  r.host_on_ms = MsSince(t_run);
  if (!failure.ok()) return darken(failure);
  if (!done) (void)LampsOff(rig);  // still running, or its event lost: dark before the wait
  Result<capture::Frame> frame = armed.Take();
  r.step_ms = MsSince(t0);
  if (!done) {
    r.may_be_lit = true;
    r.invalid = "no STEP_DONE from the controller within " + std::to_string(step_ms + kStepDoneSlackMs) +
                " ms of RUN_SEQUENCE";
    if (frame.ok()) r.frame = std::move(frame).value();
    return r;
  }
  r.step_done = std::move(*done);
  r.got_step_done = true;
  const impasto_msg_step_done& s = r.step_done.step;
  r.lamp_on_host_us = HostUs(rig, s.lamp_on_ticks);
  r.lamp_off_host_us = HostUs(rig, s.lamp_off_ticks);
  r.xsync_release_host_us = HostUs(rig, s.xsync_release_ticks);
  if (q.lamp_mask != 0) r.controller_on_ms = static_cast<uint32_t>(s.lamp_off_ticks - s.lamp_on_ticks) / 1000.0;
  IMPASTO_RETURN_IF_ERROR(Judge(q, &r, std::move(frame)));
  return r;
}

}  // namespace impasto::daemon
