// The decisions the libcamera backend makes, kept free of libcamera types so they are unit
// tested on a machine with no camera: which stream format to use, which fixed controls to
// send, whether a completed request is fresh (capture.h's contract), whether the controls
// read back from a frame's metadata are the ones requested, and how raw Bayer buffers are
// unpacked and demosaiced.  libcamera_camera.cpp copies the facts out of libcamera's
// ControlInfoMap / Request metadata / FrameMetadata into these structs and acts on the answer.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "capture/capture.h"
#include "capture/pixel_convert.h"
#include "common/result.h"
#include "imaging/image.h"

namespace impasto::capture::libcamera_logic {

// --- Controls the camera offers ---------------------------------------------------------

// One entry of the camera's ControlInfoMap, copied out: its ControlId::name() and, for
// numeric scalar controls, the limits it states (absent where the pipeline states none).
struct OfferedControl {
  std::string name;  // "ExposureTime", "AnalogueGain", "AeEnable", ...
  std::optional<double> min;
  std::optional<double> max;
  std::optional<double> def;
};

// The fixed controls sent with Camera::start() and with every request.
struct FixedControls {
  int32_t exposure_us = 0;   // controls::ExposureTime (µs, int32)
  float analogue_gain = 1.0f;  // controls::AnalogueGain (linear)
  float colour_gain_red = 1.0f;   // controls::ColourGains[0]
  float colour_gain_blue = 1.0f;  // controls::ColourGains[1]
  bool send_awb_enable = false;   // the camera offers AwbEnable (sent as false)
  bool send_colour_gains = false;  // the camera offers ColourGains
};

// Used when CaptureSettings leaves exposure/gain at 0 and the camera states no default:
// libcamera has no "current manual value" to keep, so the booth picks a stated one.
inline constexpr int32_t kDefaultExposureUs = 10000;
inline constexpr double kDefaultAnalogueGain = 1.0;

// kUnsupported naming the first control the booth needs that `offered` lacks:
// ExposureTime, AnalogueGain and AeEnable always; AwbEnable and ColourGains also for a
// processed stream (the ISP applies white balance there; raw pixels are never balanced).
Status CheckRequiredControls(const std::vector<OfferedControl>& offered, bool raw_stream,
                             const std::string& camera_id);

// The controls to send: CheckRequiredControls, then each setting resolved (0 = the camera's
// stated default, else kDefaultExposureUs / kDefaultAnalogueGain / unity colour gains) and
// checked against the stated limits (kOutOfRange naming the control, the value and limits).
Result<FixedControls> ResolveFixedControls(const CaptureSettings& settings,
                                           const std::vector<OfferedControl>& offered,
                                           bool raw_stream, const std::string& camera_id);

// --- Freshness --------------------------------------------------------------------------

// Facts about one completed request, copied out of its metadata and its buffer.
struct CompletedFrame {
  std::optional<int64_t> sensor_timestamp_ns;  // controls::SensorTimestamp
  std::optional<int32_t> exposure_us;          // controls::ExposureTime as applied
  std::optional<int64_t> frame_duration_us;    // controls::FrameDuration
  int64_t queued_at_us = 0;  // host steady clock, taken just before queueRequest()
  int64_t sequence = -1;     // FrameMetadata::sequence
};

struct FreshnessVerdict {
  bool fresh = false;
  int64_t exposure_start_us = -1;  // earliest start the facts allow; -1 for "requeue"
  std::string start_source;        // "driver" or "requeue" (FrameMeta::start_source)
};

// With a SensorTimestamp: libcamera documents it as the start of exposure of the first
// line, but a pipeline may stamp the frame-start interrupt instead (start of readout, one
// exposure later: the Raspberry Pi's unicam stamps its frame-start interrupt).  The verdict
// takes the earlier reading, timestamp − exposure (the larger of applied and requested), as
// the exposure start, so a frame is never called fresh on the generous reading; the cost is
// at most one extra frame of latency.
// Without one ("requeue"): the frame can have begun no earlier than the request's queue time
// minus `requeue_guard_us` (RequeueGuardUs), so it is fresh only if queued_at_us −
// requeue_guard_us ≥ not_before_us.
FreshnessVerdict JudgeFreshness(const CompletedFrame& frame, int64_t not_before_us,
                                 int32_t requested_exposure_us, int64_t requeue_guard_us);

// How far before its queue time a request's frame may have begun exposing: its own exposure
// plus kRequeueGuardFrames frame times, because a pipeline with an internal raw-buffer pool
// (the Raspberry Pi's, when only ISP outputs are requested) can pair a newly queued request
// with a frame the sensor delivered before it.  Frame time: FrameDuration when reported, else
// kFallbackFrameUs (4 fps, slower than any imx477 mode).
inline constexpr int kRequeueGuardFrames = 4;
inline constexpr int64_t kFallbackFrameUs = 250000;
int64_t RequeueGuardUs(int32_t exposure_us, std::optional<int64_t> frame_duration_us);

// Frames the driver skipped between two sequence numbers: 0 for the first frame or when the
// counter went backwards (a restart), else current − previous − 1.
int SequenceGap(std::optional<int64_t> previous, int64_t current);

// --- Read-back --------------------------------------------------------------------------

// What a completed request's metadata says was applied.
struct AppliedControls {
  std::optional<int32_t> exposure_us;
  std::optional<float> analogue_gain;
  std::optional<std::array<float, 2>> colour_gains;  // red, blue
};

// Tolerances: the sensor quantises exposure to whole lines, so ExposureTime may differ from
// the request by up to one line time or kExposureRelTolerance, whichever is larger; gain is
// quantised by the sensor's gain code (imx477: 1024 / (1024 − code), steps ≤ 1.6 % up to
// 16×), so AnalogueGain and ColourGains must be within kGainRelTolerance.
inline constexpr double kExposureRelTolerance = 0.02;
inline constexpr double kGainRelTolerance = 0.02;
// Upper bound on one line time: frame_duration / output rows when both are known (a frame
// holds at least its active rows), else kFallbackLineUs (longer than an imx477 line).
inline constexpr double kFallbackLineUs = 100.0;
double LineTimeBoundUs(std::optional<int64_t> frame_duration_us, int height_px);

// kDevice naming the frame, the control and both values when a read-back is missing or out
// of tolerance.  Colour gains are checked only when they were sent and are reported.
Status CheckReadback(const FixedControls& requested, const AppliedControls& applied,
                     double line_time_us, int64_t sequence, const std::string& camera_id);

// --- Stream formats ---------------------------------------------------------------------

enum class BayerPacking {
  kUnpacked,  // 8-bit: one byte a sample; 10/12/16-bit: little-endian uint16, LSB-aligned
  kCsi2,      // MIPI CSI-2 RAW10 (4 samples in 5 bytes) / RAW12 (2 samples in 3 bytes)
};
struct BayerFormat {
  BayerOrder order = BayerOrder::kRggb;  // pixel_convert.h's: the top-left 2x2, row by row
  int bits = 8;  // 8, 10, 12 or 16
  BayerPacking packing = BayerPacking::kUnpacked;
};

// libcamera PixelFormat::toString() names: "SRGGB8", "SGRBG10", "SBGGR12_CSI2P", "SRGGB16".
// nullopt for anything else (processed formats, IPU3-packed Bayer, ...).
std::optional<BayerFormat> ParseBayerFormat(std::string_view name);
// Bytes one row of `width_px` samples occupies (before any stride padding).
size_t BayerRowBytes(const BayerFormat& format, int width_px);

// Processed formats the backend converts, in order of preference.
inline constexpr std::array<std::string_view, 3> kProcessedFormats = {"BGR888", "RGB888",
                                                                      "YUYV"};

struct StreamChoice {
  std::string format;  // a libcamera PixelFormat name
  bool raw = false;
};
// With prefer_raw, the deepest Bayer format in `raw_offered` (unpacked before CSI-2 packed
// at equal depth); otherwise, or when there is none, the first of kProcessedFormats in
// `processed_offered`; a raw format again when no processed one is offered.
// kUnsupported listing both lists when nothing fits.
Result<StreamChoice> ChooseStreamFormat(bool prefer_raw,
                                        const std::vector<std::string>& raw_offered,
                                        const std::vector<std::string>& processed_offered,
                                        const std::string& camera_id);

// --- Raw frames -------------------------------------------------------------------------

// The samples of a Bayer frame at their native depth (0 .. 2^bits − 1), row-major.
// kOutOfRange when the buffer is shorter than the geometry or an unpacked sample exceeds the
// depth (a driver delivering MSB-aligned samples would otherwise be read as garbage).
Result<std::vector<uint16_t>> UnpackBayer(std::span<const uint8_t> data, int width_px,
                                          int height_px, size_t stride_bytes,
                                          const BayerFormat& format);

// A raw frame to 16-bit RGB through pixel_convert's BayerToRgb16 (widening by bit
// replication, bilinear cv::demosaicing), so every backend demosaics alike.  Unpacked
// formats go straight in; CSI-2 packed ones are unpacked first (UnpackBayer).  No
// black-level subtraction: codes stay as delivered.
Result<imaging::ImageU16> RawFrameToRgb16(std::span<const uint8_t> data, int width_px,
                                          int height_px, size_t stride_bytes,
                                          const BayerFormat& format);

}  // namespace impasto::capture::libcamera_logic
