// One hardware-timed step (camera_trigger "controller", docs/daemon.md "Hardware-timed steps"):
// the controller's sequencer lights the step's lamps, waits settle_ms, raises the camera's
// trigger input and watches the camera's X-sync contact (firmware/core/sequencer.h); the
// daemon only loads the step, arms the camera, runs it and reads STEP_DONE.
//
// The race: a triggered camera takes the first edge after it is armed, so it must be waiting
// before the edge.  Capture() runs on a thread started before RUN_SEQUENCE, and RUN_SEQUENCE
// goes out only once that thread has entered Capture(); the edge then comes settle_ms later,
// which must cover the camera's own arming (the sim camera's first `get`: under 1 ms; a real
// camera's trigger-mode latency).  A camera that still misses it times out, and the step is
// retaken like any other spoilt step.
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "capture/capture.h"
#include "common/result.h"
#include "daemon/config.h"
#include "daemon/rig_link.h"
#include "rig/rig_client.h"

namespace impasto::daemon {

struct TriggeredStepRequest {
  uint16_t lamp_mask = 0;    // 0: the dark step (trigger, no lamp)
  std::string lamp;          // bundle lamp name for messages, "" for the dark step
  int settle_ms = 0;         // lamp on -> trigger edge
  int trigger_pulse_us = 1000;
  int xsync_timeout_ms = 1000;  // trigger edge -> X-sync closed and released
  int frame_timeout_ms = 3000;  // the camera's delivery after the step, on top of the above
  CurrentBand band;          // checked on lit steps
};

struct TriggeredStepResult {
  std::optional<capture::Frame> frame;
  rig::RigEvent step_done;     // valid when got_step_done
  bool got_step_done = false;
  std::optional<int64_t> lamp_on_host_us, lamp_off_host_us, xsync_release_host_us;
  // Why this frame cannot be trusted although nothing failed outright: the caller retakes the
  // step.  "" when the frame is good.
  std::string invalid;
  double host_on_ms = 0.0;     // RUN_SEQUENCE sent -> STEP_DONE received: an upper bound
  std::optional<double> controller_on_ms;  // lamp_off - lamp_on, by the controller's clock
  // No STEP_DONE came: the step may still be running, so the caller switches every lamp off.
  bool may_be_lit = false;
  double step_ms = 0.0;        // LOAD_STEP sent -> frame and STEP_DONE in hand

  // The record for the frame's sidecar and the job's frame log: STEP_DONE's fields with
  // host times (steady-clock microseconds, rig::HostNowUs), flags by name, the camera's
  // FrameMeta.
  nlohmann::json Json() const;
};

// Names of the STEP_DONE flags set in `flags` ("xsync_timeout", "current_low", ...).
nlohmann::json StepFlagNames(uint8_t flags);

// Runs one step.  `before_run` is called just before RUN_SEQUENCE (the dose ledger's "on"
// record goes down there, before any light); `alive` is polled while waiting (a stop, a lost
// link).  Errors: a refused or failed command, a camera error other than a timeout, a
// `before_run` or `alive` failure, and a lit lamp that draws no current at all (< 50 mA, the
// firmware's CURRENT_LOW: a blown lamp or a dead sensor, which blinds the stuck-lamp guard;
// retaking cannot help).  Everything that a retake can cure sets `invalid` instead: no
// STEP_DONE, an X-sync fault, a current outside the band, no frame from the camera.
Result<TriggeredStepResult> RunTriggeredStep(const TriggeredStepRequest& request, rig::RigClient* rig,
                                             RigLink* link, capture::Camera* camera,
                                             const std::function<Status()>& before_run,
                                             const std::function<Status()>& alive);

}  // namespace impasto::daemon
