#include "capture/libcamera_controls.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <sstream>

namespace impasto::capture::libcamera_logic {
namespace {

const OfferedControl* Find(const std::vector<OfferedControl>& offered, std::string_view name) {
  for (const OfferedControl& c : offered) {
    if (c.name == name) return &c;
  }
  return nullptr;
}

std::string Num(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

// The value to send for one numeric setting: the request, else the camera's default, else
// the booth's; then checked against the camera's stated limits.
Result<double> ResolveOne(double requested, const OfferedControl& control, double booth_default,
                          const char* unit, const std::string& camera_id) {
  if (!std::isfinite(requested) || requested < 0.0) {
    return MakeError(ErrorCode::kInvalidArgument,
                     control.name + " " + Num(requested) + unit + " is not a usable setting",
                     camera_id);
  }
  double value = requested;
  if (value == 0.0) value = (control.def && *control.def > 0.0) ? *control.def : booth_default;
  const bool below = control.min && value < *control.min;
  const bool above = control.max && value > *control.max;
  if (below || above) {
    return MakeError(ErrorCode::kOutOfRange,
                     control.name + " " + Num(value) + unit + " is outside the camera's " +
                         (control.min ? Num(*control.min) : "?") + ".." +
                         (control.max ? Num(*control.max) : "?") + unit,
                     camera_id);
  }
  return value;
}

bool Within(double applied, double requested, double tolerance) {
  return std::abs(applied - requested) <= tolerance;
}

Status Mismatch(const std::string& control, double applied, double requested, double tolerance,
                const char* unit, int64_t sequence, const std::string& camera_id) {
  return MakeError(ErrorCode::kDevice,
                   "frame " + std::to_string(sequence) + ": " + control + " read back " +
                       Num(applied) + unit + ", requested " + Num(requested) + unit +
                       " (tolerance " + Num(tolerance) + unit + ")",
                   camera_id);
}

Status Missing(const char* control, int64_t sequence, const std::string& camera_id) {
  return MakeError(ErrorCode::kDevice,
                   "frame " + std::to_string(sequence) + ": metadata lacks " + control +
                       ", so the fixed setting cannot be confirmed",
                   camera_id);
}

Status CheckGain(const char* control, float applied, float requested, int64_t sequence,
                 const std::string& camera_id) {
  const double tolerance = kGainRelTolerance * requested;
  if (Within(applied, requested, tolerance)) return OkStatus();
  return Mismatch(control, applied, requested, tolerance, "", sequence, camera_id);
}

std::optional<BayerOrder> ParseOrder(std::string_view s) {
  if (s == "RGGB") return BayerOrder::kRggb;
  if (s == "GRBG") return BayerOrder::kGrbg;
  if (s == "GBRG") return BayerOrder::kGbrg;
  if (s == "BGGR") return BayerOrder::kBggr;
  return std::nullopt;
}

// CSI-2 RAW10: bytes 0..3 hold bits 9..2 of samples 0..3, byte 4 their bits 1..0, sample k
// in bits 2k+1..2k (MIPI CSI-2 RAW10 packing, as the Linux V4L2 docs of
// V4L2_PIX_FMT_SRGGB10P draw it).
void UnpackCsi2Raw10Row(const uint8_t* in, int width_px, uint16_t* out) {
  for (int x = 0; x < width_px; ++x) {
    const uint8_t* group = in + static_cast<size_t>(x / 4) * 5;
    const int k = x % 4;
    out[x] = static_cast<uint16_t>((group[k] << 2) | ((group[4] >> (2 * k)) & 0x3));
  }
}

// CSI-2 RAW12: bytes 0..1 hold bits 11..4 of samples 0..1, byte 2 their bits 3..0, sample k
// in bits 4k+3..4k (MIPI CSI-2 RAW12 packing, as the Linux V4L2 docs of
// V4L2_PIX_FMT_SRGGB12P draw it).
void UnpackCsi2Raw12Row(const uint8_t* in, int width_px, uint16_t* out) {
  for (int x = 0; x < width_px; ++x) {
    const uint8_t* group = in + static_cast<size_t>(x / 2) * 3;
    const int k = x % 2;
    out[x] = static_cast<uint16_t>((group[k] << 4) | ((group[2] >> (4 * k)) & 0xF));
  }
}

// Returns false at the first sample above the format's depth.
bool UnpackPlainRow(const uint8_t* in, int width_px, int bits, uint16_t* out) {
  if (bits == 8) {
    std::copy(in, in + width_px, out);
    return true;
  }
  const uint32_t max_code = (1u << bits) - 1u;
  for (int x = 0; x < width_px; ++x) {
    const uint32_t v = in[2 * x] | (static_cast<uint32_t>(in[2 * x + 1]) << 8);
    if (v > max_code) return false;
    out[x] = static_cast<uint16_t>(v);
  }
  return true;
}

}  // namespace

Status CheckRequiredControls(const std::vector<OfferedControl>& offered, bool raw_stream,
                             const std::string& camera_id) {
  std::vector<const char*> required = {"ExposureTime", "AnalogueGain", "AeEnable"};
  if (!raw_stream) {
    required.push_back("AwbEnable");
    required.push_back("ColourGains");
  }
  for (const char* name : required) {
    if (Find(offered, name) == nullptr) {
      return MakeError(ErrorCode::kUnsupported,
                       std::string("camera offers no ") + name +
                           " control, so the booth cannot hold its capture settings fixed",
                       camera_id);
    }
  }
  return OkStatus();
}

Result<FixedControls> ResolveFixedControls(const CaptureSettings& settings,
                                           const std::vector<OfferedControl>& offered,
                                           bool raw_stream, const std::string& camera_id) {
  IMPASTO_RETURN_IF_ERROR(CheckRequiredControls(offered, raw_stream, camera_id));
  FixedControls fixed;
  IMPASTO_ASSIGN_OR_RETURN(double exposure_us,
                           ResolveOne(settings.exposure_us, *Find(offered, "ExposureTime"),
                                      kDefaultExposureUs, " µs", camera_id));
  // ExposureTime is int32 µs in libcamera: round, and never send 0 (0 means "auto" there).
  fixed.exposure_us = std::max<int32_t>(1, static_cast<int32_t>(std::lround(exposure_us)));
  IMPASTO_ASSIGN_OR_RETURN(double gain,
                           ResolveOne(settings.analogue_gain, *Find(offered, "AnalogueGain"),
                                      kDefaultAnalogueGain, "", camera_id));
  fixed.analogue_gain = static_cast<float>(gain);
  fixed.send_awb_enable = Find(offered, "AwbEnable") != nullptr;
  const OfferedControl* colour = Find(offered, "ColourGains");
  fixed.send_colour_gains = colour != nullptr;
  if (colour != nullptr) {
    // Unity rather than the camera's default: the booth's flat field divides out the lamp
    // colour, so the only requirement is that the gains never change.
    OfferedControl red = *colour, blue = *colour;
    red.name = "ColourGains[red]";
    blue.name = "ColourGains[blue]";
    red.def = blue.def = std::nullopt;
    IMPASTO_ASSIGN_OR_RETURN(double r,
                             ResolveOne(settings.colour_gain_red, red, 1.0, "", camera_id));
    IMPASTO_ASSIGN_OR_RETURN(double b,
                             ResolveOne(settings.colour_gain_blue, blue, 1.0, "", camera_id));
    fixed.colour_gain_red = static_cast<float>(r);
    fixed.colour_gain_blue = static_cast<float>(b);
  }
  return fixed;
}

FreshnessVerdict JudgeFreshness(const CompletedFrame& frame, int64_t not_before_us,
                                int32_t requested_exposure_us, int64_t requeue_guard_us) {
  FreshnessVerdict v;
  if (frame.sensor_timestamp_ns) {
    // Floor division: floor(t_ns / 1000) ≥ n exactly when t_ns ≥ 1000 n, so no rounding
    // can let a frame 1 ns early through.
    const int64_t ts = *frame.sensor_timestamp_ns;
    const int64_t ts_us = ts >= 0 ? ts / 1000 : -((-ts + 999) / 1000);
    const int64_t exposure =
        std::max<int64_t>(requested_exposure_us, frame.exposure_us.value_or(0));
    v.exposure_start_us = ts_us - exposure;
    v.start_source = "driver";
    v.fresh = v.exposure_start_us >= not_before_us;
    return v;
  }
  v.start_source = "requeue";
  v.fresh = frame.queued_at_us - requeue_guard_us >= not_before_us;
  return v;
}

int64_t RequeueGuardUs(int32_t exposure_us, std::optional<int64_t> frame_duration_us) {
  const int64_t frame_us =
      frame_duration_us && *frame_duration_us > 0 ? *frame_duration_us : kFallbackFrameUs;
  return std::max<int64_t>(exposure_us, 0) + kRequeueGuardFrames * frame_us;
}

int SequenceGap(std::optional<int64_t> previous, int64_t current) {
  if (!previous || current <= *previous) return 0;
  return static_cast<int>(current - *previous - 1);
}

double LineTimeBoundUs(std::optional<int64_t> frame_duration_us, int height_px) {
  if (frame_duration_us && *frame_duration_us > 0 && height_px > 0) {
    return static_cast<double>(*frame_duration_us) / height_px;
  }
  return kFallbackLineUs;
}

Status CheckReadback(const FixedControls& requested, const AppliedControls& applied,
                     double line_time_us, int64_t sequence, const std::string& camera_id) {
  if (!applied.exposure_us) return Missing("ExposureTime", sequence, camera_id);
  const double exposure_tol =
      std::max(kExposureRelTolerance * requested.exposure_us, line_time_us);
  if (!Within(*applied.exposure_us, requested.exposure_us, exposure_tol)) {
    return Mismatch("ExposureTime", *applied.exposure_us, requested.exposure_us, exposure_tol,
                    " µs", sequence, camera_id);
  }
  if (!applied.analogue_gain) return Missing("AnalogueGain", sequence, camera_id);
  IMPASTO_RETURN_IF_ERROR(CheckGain("AnalogueGain", *applied.analogue_gain,
                                    requested.analogue_gain, sequence, camera_id));
  if (requested.send_colour_gains && applied.colour_gains) {
    IMPASTO_RETURN_IF_ERROR(CheckGain("ColourGains[red]", (*applied.colour_gains)[0],
                                      requested.colour_gain_red, sequence, camera_id));
    IMPASTO_RETURN_IF_ERROR(CheckGain("ColourGains[blue]", (*applied.colour_gains)[1],
                                      requested.colour_gain_blue, sequence, camera_id));
  }
  return OkStatus();
}

std::optional<BayerFormat> ParseBayerFormat(std::string_view name) {
  if (name.size() < 6 || name[0] != 'S') return std::nullopt;
  const std::optional<BayerOrder> order = ParseOrder(name.substr(1, 4));
  if (!order) return std::nullopt;
  std::string_view rest = name.substr(5);
  BayerFormat f;
  f.order = *order;
  if (rest.size() > 6 && rest.substr(rest.size() - 6) == "_CSI2P") {
    f.packing = BayerPacking::kCsi2;
    rest.remove_suffix(6);
  }
  if (rest == "8") f.bits = 8;
  else if (rest == "10") f.bits = 10;
  else if (rest == "12") f.bits = 12;
  else if (rest == "16") f.bits = 16;
  else return std::nullopt;
  // CSI-2 packing exists for 10 and 12 bits only (8 is already packed; 14 is not handled).
  if (f.packing == BayerPacking::kCsi2 && f.bits != 10 && f.bits != 12) return std::nullopt;
  return f;
}

size_t BayerRowBytes(const BayerFormat& format, int width_px) {
  const size_t w = static_cast<size_t>(std::max(width_px, 0));
  if (format.packing == BayerPacking::kCsi2) {
    return format.bits == 10 ? (w + 3) / 4 * 5 : (w + 1) / 2 * 3;
  }
  return format.bits == 8 ? w : 2 * w;
}

Result<StreamChoice> ChooseStreamFormat(bool prefer_raw,
                                        const std::vector<std::string>& raw_offered,
                                        const std::vector<std::string>& processed_offered,
                                        const std::string& camera_id) {
  std::optional<StreamChoice> best_raw;
  int best_rank = -1;
  for (const std::string& name : raw_offered) {
    const std::optional<BayerFormat> f = ParseBayerFormat(name);
    if (!f) continue;
    const int rank = 2 * f->bits + (f->packing == BayerPacking::kUnpacked ? 1 : 0);
    if (rank > best_rank) {
      best_rank = rank;
      best_raw = StreamChoice{name, true};
    }
  }
  if (prefer_raw && best_raw) return *best_raw;
  for (std::string_view wanted : kProcessedFormats) {
    for (const std::string& name : processed_offered) {
      if (name == wanted) return StreamChoice{name, false};
    }
  }
  if (best_raw) return *best_raw;
  std::string listed;
  for (const auto* list : {&raw_offered, &processed_offered}) {
    for (const std::string& name : *list) listed += (listed.empty() ? "" : ", ") + name;
  }
  return MakeError(ErrorCode::kUnsupported,
                   "camera offers no format the booth converts (offered: " +
                       (listed.empty() ? std::string("none") : listed) +
                       "; wanted a Bayer SRGGB/SGRBG/SGBRG/SBGGR 8/10/12/16 or BGR888/RGB888/YUYV)",
                   camera_id);
}

Result<std::vector<uint16_t>> UnpackBayer(std::span<const uint8_t> data, int width_px,
                                          int height_px, size_t stride_bytes,
                                          const BayerFormat& format) {
  const size_t row_bytes = BayerRowBytes(format, width_px);
  if (width_px <= 0 || height_px <= 0 || stride_bytes < row_bytes) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "Bayer frame " + std::to_string(width_px) + "x" + std::to_string(height_px) +
                         " with stride " + std::to_string(stride_bytes) +
                         " bytes (a row needs " + std::to_string(row_bytes) + ")");
  }
  const size_t needed = stride_bytes * (static_cast<size_t>(height_px) - 1) + row_bytes;
  if (data.size() < needed) {
    return MakeError(ErrorCode::kOutOfRange, "Bayer buffer holds " +
                                                 std::to_string(data.size()) +
                                                 " bytes, the frame needs " +
                                                 std::to_string(needed));
  }
  std::vector<uint16_t> out(static_cast<size_t>(width_px) * height_px);
  for (int y = 0; y < height_px; ++y) {
    const uint8_t* in = data.data() + static_cast<size_t>(y) * stride_bytes;
    uint16_t* row = out.data() + static_cast<size_t>(y) * width_px;
    if (format.packing == BayerPacking::kCsi2) {
      if (format.bits == 10) UnpackCsi2Raw10Row(in, width_px, row);
      else UnpackCsi2Raw12Row(in, width_px, row);
    } else if (!UnpackPlainRow(in, width_px, format.bits, row)) {
      return MakeError(ErrorCode::kOutOfRange,
                       "row " + std::to_string(y) + " holds a sample above " +
                           std::to_string(format.bits) + " bits (MSB-aligned data?)");
    }
  }
  return out;
}

Result<imaging::ImageU16> RawFrameToRgb16(std::span<const uint8_t> data, int width_px,
                                          int height_px, size_t stride_bytes,
                                          const BayerFormat& format) {
  if (format.packing == BayerPacking::kUnpacked) {
    return BayerToRgb16(data, width_px, height_px, stride_bytes, format.order, format.bits);
  }
  IMPASTO_ASSIGN_OR_RETURN(std::vector<uint16_t> codes,
                           UnpackBayer(data, width_px, height_px, stride_bytes, format));
  // BayerToRgb16 reads little-endian 16-bit words; the booth's hosts (x86-64, AArch64 Pi)
  // are little-endian, so the vector's bytes already are those words.
  static_assert(std::endian::native == std::endian::little);
  std::span<const uint8_t> words(reinterpret_cast<const uint8_t*>(codes.data()),
                                 codes.size() * sizeof(uint16_t));
  return BayerToRgb16(words, width_px, height_px, static_cast<size_t>(width_px) * 2,
                      format.order, format.bits);
}

}  // namespace impasto::capture::libcamera_logic
