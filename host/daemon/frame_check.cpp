// Frame checks: size, clipping, signal.
#include "daemon/frame_check.h"

#include <cstdio>

namespace impasto::daemon {

FrameStats MeasureFrame(const imaging::ImageU16& frame, const FrameLimits& limits) {
  FrameStats s;
  const size_t n = frame.sample_count();
  if (n == 0) return s;
  const double clip = limits.saturation_fraction * limits.white_level;
  double sum = 0.0;
  size_t saturated = 0;
  for (size_t i = 0; i < n; ++i) {
    const double v = frame.data()[i];
    sum += v;
    saturated += v >= clip ? 1 : 0;
  }
  const double range = limits.white_level - limits.black_level;
  s.mean_above_black_fraction = range > 0.0 ? (sum / static_cast<double>(n) - limits.black_level) / range : 0.0;
  s.saturated_fraction = static_cast<double>(saturated) / static_cast<double>(n);
  return s;
}

Status CheckFrame(const imaging::ImageU16& frame, const FrameLimits& limits, bool dark,
                  const std::string& what) {
  if (frame.channels() != 3 && frame.channels() != 1) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "has " + std::to_string(frame.channels()) + " channels (1 or 3 expected)", what);
  }
  if (limits.width_px > 0 && (frame.width() != limits.width_px || frame.height() != limits.height_px)) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "is " + std::to_string(frame.width()) + "x" + std::to_string(frame.height()) +
                         ", the calibration expects " + std::to_string(limits.width_px) + "x" +
                         std::to_string(limits.height_px),
                     what);
  }
  const FrameStats s = MeasureFrame(frame, limits);
  char buf[160];
  if (s.saturated_fraction > limits.max_saturated_fraction) {
    std::snprintf(buf, sizeof buf, "%.2f %% of its samples are clipped (limit %.2f %%): lower the exposure",
                  100.0 * s.saturated_fraction, 100.0 * limits.max_saturated_fraction);
    return MakeError(ErrorCode::kOutOfRange, buf, what);
  }
  if (dark && s.mean_above_black_fraction > limits.max_dark_fraction) {
    std::snprintf(buf, sizeof buf,
                  "is not dark: mean %.1f %% of the range above black (limit %.1f %%): a lamp "
                  "or stray light is on",
                  100.0 * s.mean_above_black_fraction, 100.0 * limits.max_dark_fraction);
    return MakeError(ErrorCode::kOutOfRange, buf, what);
  }
  if (!dark && s.mean_above_black_fraction < limits.min_signal_fraction) {
    std::snprintf(buf, sizeof buf,
                  "is too dark: mean %.2f %% of the range above black (limit %.2f %%): lamp not "
                  "lit, or exposure too short",
                  100.0 * s.mean_above_black_fraction, 100.0 * limits.min_signal_fraction);
    return MakeError(ErrorCode::kOutOfRange, buf, what);
  }
  return OkStatus();
}

}  // namespace impasto::daemon
