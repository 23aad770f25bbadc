// Camera: the one abstract interface of host/capture, because the booth has several real
// backends (V4L2 for UVC/USB cameras, libcamera for CSI sensors) plus a simulated one that
// replays a stack directory for tests and the demo.  Vendor types (V4L2 buffers, libcamera
// requests) never cross this header: each backend keeps them in its own .cpp (pimpl).
//
// Life cycle: Make*Camera() builds a closed camera; Open() acquires the device, applies the
// fixed capture settings and starts streaming; Capture() returns a fresh frame; Close() (also
// run by the destructor) stops streaming and releases the device.  A Camera is used from one
// thread at a time.
//
// The fresh-frame contract, which every backend keeps (the estimator is only as good as the
// frame labelled "lamp AZ090"): Capture(request) returns a frame whose exposure started at or
// after request.not_before_us -- the lamp-on time, or the call's own time.  Buffers the driver
// filled earlier (queued before the lamp was lit, or exposed under the previous lamp) are
// discarded and requeued, never returned; when the backend cannot tell when a frame's
// exposure began it must not guess -- it discards every frame already queued at the call and
// returns the first one the driver completes after that (stated in FrameMeta::start_source).
// A driver sequence gap (a dropped frame) is counted in FrameMeta and is an error when it
// falls between the stale frames discarded and the frame returned only if the backend could
// then no longer prove the frame fresh.  No fresh frame within the timeout is kTimeout naming
// the device and saying how many stale frames were discarded.
//
// Times are host steady-clock microseconds (std::chrono::steady_clock, which on Linux is
// CLOCK_MONOTONIC: the clock of V4L2's MONOTONIC timestamps, of libcamera's SensorTimestamp,
// and of rig::HostNowUs()).
#pragma once

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "common/result.h"
#include "imaging/image.h"

namespace impasto::capture {

// What a camera is, as far as the booth cares.
struct CameraInfo {
  std::string backend;          // "v4l2", "libcamera", "sim"
  std::string id;               // device path, libcamera id, or stack directory
  std::string model;            // driver card name, libcamera Model property, "impasto-sim"
  int sensor_width_px = 0;      // full pixel array (0 when the backend cannot tell)
  int sensor_height_px = 0;
  std::vector<std::string> formats;  // pixel formats offered, as FourCC/libcamera names
  // After Open(): what the backend could not fix or read back (a control the device lacks),
  // one sentence each, so a run can record and log it; empty when everything is fixed.
  std::vector<std::string> notes;
};

// Fixed capture settings: the booth never lets the camera choose.  Auto exposure, auto gain
// and auto white balance are switched off at Open(); exposure and gain are set and read back.
// A camera that cannot hold them is refused at Open() with kUnsupported naming the control.
struct CaptureSettings {
  double exposure_us = 0.0;     // 0 = keep the device's current manual value (still fixed)
  double analogue_gain = 0.0;   // 0 = keep the device's current value; else linear gain
  // Fixed white-balance gains (red, blue) where the backend applies colour gains; 0 = unity.
  double colour_gain_red = 0.0;
  double colour_gain_blue = 0.0;
  // Prefer a raw Bayer stream (demosaiced on the host) when the camera offers one.
  bool prefer_raw = true;
};

// Requested stream geometry and settings.  The driver may adjust the size; Describe() after
// Open() reports what was granted through CameraInfo and the frames carry their own size.
struct StreamRequest {
  int width_px = 0;   // 0 = the backend's default
  int height_px = 0;
  CaptureSettings settings;
};

// What the camera says about one frame; travels with the frame into the stack and the
// archive's report.
struct FrameMeta {
  int64_t sequence = -1;           // driver frame counter (V4L2 buf.sequence); -1 unknown
  int64_t exposure_start_us = -1;  // host steady clock; -1 unknown (see start_source)
  int64_t timestamp_us = -1;       // the driver's own timestamp of the frame, host clock
  // How exposure_start_us was obtained: "driver" (driver timestamp of start of exposure),
  // "driver-eof" (end-of-frame timestamp minus exposure and readout), "requeue" (no usable
  // timestamp: freshness by discarding everything queued at the call), "render" (simulated).
  std::string start_source;
  double exposure_us = 0.0;        // applied, as read back from the device (0 unknown)
  double analogue_gain = 0.0;      // applied, as read back (0 unknown)
  std::string pixel_format;        // as delivered: "RGB3", "YUYV", "RGGB", "SRGGB10", ...
  int stale_discarded = 0;         // buffers discarded because they began before not_before_us
  int sequence_gap = 0;            // frames the driver dropped since the previous frame
};

struct Frame {
  imaging::ImageU16 image;
  FrameMeta meta;
};

struct FrameRequest {
  int timeout_ms = 3000;
  // The frame's exposure must start at or after this host steady-clock time; -1 = the time
  // of the call.
  int64_t not_before_us = -1;
};

// Host steady-clock microseconds now (the time base of FrameMeta and FrameRequest).
int64_t SteadyNowUs();

class Camera {
 public:
  virtual ~Camera() = default;

  // Acquires the device and starts streaming.  Errors name the device.
  virtual Status Open() = 0;
  // Model, sensor size and formats.  Works before Open() where the backend allows it.
  virtual Result<CameraInfo> Describe() const = 0;
  // A fresh frame (the contract above): 3-channel RGB at 16 bits (8-bit sources scaled by
  // 65535/255, 10/12-bit raw scaled to 16), with its metadata.  Codes are as delivered, not
  // linearised.  kTimeout when no fresh frame arrived within request.timeout_ms.
  virtual Result<Frame> Capture(const FrameRequest& request) = 0;
  // Capture() with not_before = now, image only.
  Result<imaging::ImageU16> CaptureFrame(int timeout_ms);
  // Stops streaming and releases the device; safe to call twice.
  virtual void Close() = 0;
};

// --- V4L2 (IMPASTO_WITH_V4L2) ---------------------------------------------------------
// Capture devices among /dev/video*: those whose VIDIOC_QUERYCAP reports video capture.
// An empty list (not an error) when there are none; kUnsupported when built without V4L2.
Result<std::vector<CameraInfo>> ListV4l2Cameras();
std::unique_ptr<Camera> MakeV4l2Camera(std::string device_path, StreamRequest request = {});

// --- libcamera (IMPASTO_WITH_LIBCAMERA) -----------------------------------------------
// Starts a CameraManager, lists its cameras, stops it.  Empty list when none.
Result<std::vector<CameraInfo>> ListLibcameraCameras();
std::unique_ptr<Camera> MakeLibcameraCamera(std::string camera_id, StreamRequest request = {});

// --- Simulated ------------------------------------------------------------------------
// The argument of a "sim:" camera spec: "STACK_DIR" or "STACK_DIR?control=CONTROL_SOCKET".
//   STACK_DIR alone: replays the stack's frames (anything imaging::ReadStack reads) in order;
//     CaptureFrame() fails with kOutOfRange after the last frame.
//   with ?control=: closed loop.  Each CaptureFrame() asks the lamp controller simulator
//     (impasto-fw-sim's control socket, firmware/README.md) `get` and returns what the camera
//     would see under the lamps lit at that moment (`lit=`, or `lamps=` from a simulator
//     that does not report `lit`): stack frame k (0-based, the stack's own order) is
//     controller lamp bit k; no lamp gives the stack's dark frame (a frame at its black
//     level when it has none); several lamps give the sum of their frames minus (n - 1)
//     darks, clamped to 0..65535, since light adds linearly.  A lit bit with no frame in the
//     stack is kNotFound naming the bit; an unreachable controller is kDevice naming the
//     socket.  Frames are read on first use and kept until Close().
//   with ?control=SOCKET&trigger=controller: closed loop with the camera's trigger input
//     wired to the controller, as a real triggered camera.  Capture() reads the controller's
//     trigger count (`pulses=`) at the call, waits for the next rising edge, and renders the
//     frame under the lamps lit *at that edge* (`trig_lit=`), not at the call or at the
//     return; FrameMeta::sequence is the trigger count, exposure_start_us the edge's host time
//     (`trig_ticks=`: the simulator runs on this machine's CLOCK_MONOTONIC), start_source
//     "trigger".  An edge before request.not_before_us is discarded (stale_discarded); two
//     edges between reads 1 ms apart is kDevice (the first edge's lamps are unknown); no edge
//     within request.timeout_ms is kTimeout naming the socket.  `trigger=none` is the default.
// Only the last "?control=" separates the options from the directory, so a directory name with
// '?' still works; after it, options are '&'-separated (so the socket path cannot hold '&'),
// and an unknown option is kInvalidArgument.
struct SimCameraSpec {
  std::filesystem::path stack_dir;
  std::filesystem::path control_socket;  // empty = in-order replay
  bool triggered = false;                // trigger=controller: wait for the controller's edge
};
// Splits the argument; kInvalidArgument (naming `arg`) for an empty directory or socket.
Result<SimCameraSpec> ParseSimCameraSpec(const std::string& arg);

Result<std::vector<CameraInfo>> ListSimCameras(const std::filesystem::path& stack_dir);
// `arg` as above.  An argument ParseSimCameraSpec refuses gives a camera whose Open() fails
// with that error.
std::unique_ptr<Camera> MakeSimCamera(const std::string& arg);

// Which backends this build compiled in (for `impasto --version` style reports).
bool HaveV4l2Backend();
bool HaveLibcameraBackend();

}  // namespace impasto::capture
