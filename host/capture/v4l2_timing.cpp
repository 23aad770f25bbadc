#include "capture/v4l2_timing.h"

#include <linux/videodev2.h>

#include <algorithm>
#include <cstdio>

namespace impasto::capture::v4l2 {
namespace {

FreshnessVerdict Unusable(std::string why) {
  FreshnessVerdict v;
  v.why = std::move(why);
  return v;
}

}  // namespace

FreshnessVerdict JudgeFreshness(uint32_t flags, int64_t timestamp_us, const StreamTiming& timing,
                                int64_t dequeued_at_us, int64_t not_before_us) {
  if ((flags & V4L2_BUF_FLAG_TIMESTAMP_MASK) != V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC) {
    return Unusable("timestamps are not CLOCK_MONOTONIC (buffer flags 0x" + [&] {
      char hex[16];
      std::snprintf(hex, sizeof hex, "%x", flags);
      return std::string(hex);
    }() + ")");
  }
  if (timestamp_us <= 0) return Unusable("the driver left the timestamp at zero");
  const bool soe = (flags & V4L2_BUF_FLAG_TSTAMP_SRC_MASK) == V4L2_BUF_FLAG_TSTAMP_SRC_SOE;
  const int64_t interval = std::max<int64_t>(timing.frame_interval_us, 0);
  // An SOE stamp precedes the frame's completion; an EOF stamp may be the nominal end.
  const int64_t allowed_lead_us = soe ? 0 : interval;
  if (timestamp_us > dequeued_at_us + allowed_lead_us) {
    return Unusable("timestamp " + std::to_string(timestamp_us) + " us is " +
                    std::to_string(timestamp_us - dequeued_at_us) +
                    " us after the frame was dequeued (another clock?)");
  }
  FreshnessVerdict v;
  if (soe) {
    v.exposure_start_us = timestamp_us;
    v.start_source = "driver";
  } else {
    if (interval <= 0) {
      return Unusable("end-of-frame timestamps with no known frame interval to bound readout");
    }
    const double exposure_bound_us =
        timing.exposure_us > 0 ? timing.exposure_us : static_cast<double>(interval);
    v.exposure_start_us = timestamp_us - interval - static_cast<int64_t>(exposure_bound_us + 0.5);
    v.start_source = "driver-eof";
  }
  v.freshness = v.exposure_start_us >= not_before_us ? Freshness::kFresh : Freshness::kStale;
  return v;
}

int SequenceGap(int64_t previous_sequence, uint32_t sequence) {
  if (previous_sequence < 0) return 0;
  // Unsigned subtraction handles the 32-bit wrap; a repeated or older number is no gap.
  const uint32_t step = sequence - static_cast<uint32_t>(previous_sequence);
  if (step == 0 || step > 0x7fffffffu) return 0;
  return static_cast<int>(step - 1);
}

Status CheckFreshFrame(const FrameMeta& meta, int64_t not_before_us, const std::string& device) {
  if (meta.start_source == "requeue") return OkStatus();
  const std::string frame = "frame " + std::to_string(meta.sequence);
  if (meta.exposure_start_us < 0) {
    return MakeError(ErrorCode::kInternal,
                     frame + " carries no exposure start (source \"" + meta.start_source +
                         "\"), so it cannot be shown fresh",
                     device);
  }
  if (meta.exposure_start_us < not_before_us) {
    return MakeError(ErrorCode::kInternal,
                     frame + " began exposing at " + std::to_string(meta.exposure_start_us) +
                         " us, " + std::to_string(not_before_us - meta.exposure_start_us) +
                         " us before not_before " + std::to_string(not_before_us) + " us",
                     device);
  }
  return OkStatus();
}

}  // namespace impasto::capture::v4l2
