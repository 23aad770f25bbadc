// Camera: the one abstract interface of host/capture, because the booth has several real
// backends (V4L2 for UVC/USB cameras, libcamera for CSI sensors) plus a simulated one that
// replays a stack directory for tests and the demo.  Vendor types (V4L2 buffers, libcamera
// requests) never cross this header: each backend keeps them in its own .cpp (pimpl).
//
// Life cycle: Make*Camera() builds a closed camera; Open() acquires the device and starts
// streaming; CaptureFrame() returns the next frame; Close() (also run by the destructor)
// stops streaming and releases the device.  A Camera is used from one thread at a time.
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
};

// Requested stream geometry.  The driver may adjust it; Describe() after Open() reports what
// was granted through CameraInfo and the frames carry their own size.
struct StreamRequest {
  int width_px = 0;   // 0 = the backend's default
  int height_px = 0;
};

class Camera {
 public:
  virtual ~Camera() = default;

  // Acquires the device and starts streaming.  Errors name the device.
  virtual Status Open() = 0;
  // Model, sensor size and formats.  Works before Open() where the backend allows it.
  virtual Result<CameraInfo> Describe() const = 0;
  // The next frame: 3-channel RGB at 16 bits (8-bit sources scaled by 65535/255), or as
  // delivered for 16-bit data.  Codes are as delivered, not linearised.  kTimeout when no
  // frame arrived within `timeout_ms`.
  virtual Result<imaging::ImageU16> CaptureFrame(int timeout_ms) = 0;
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
// Only the last "?control=" separates the socket, so a directory name with '?' still works.
struct SimCameraSpec {
  std::filesystem::path stack_dir;
  std::filesystem::path control_socket;  // empty = in-order replay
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
