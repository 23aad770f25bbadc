// When did a V4L2 buffer's exposure begin?  The pure half of the fresh-frame contract
// (capture.h): given what DQBUF said about a buffer (its flags and timestamp), what the
// camera was set to (exposure) and how fast it streams (frame interval), decide whether the
// frame is provably fresh, provably stale, or cannot be judged from its timestamp at all.
// No device, no ioctl: the V4L2 backend feeds it, the unit tests feed it by hand.
//
// Timestamp kinds (V4L2 spec, "struct v4l2_buffer", buffer flags):
//   V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC  CLOCK_MONOTONIC, the host steady clock: usable.
//   ..._UNKNOWN, ..._COPY              another clock, or copied from an output buffer: unusable.
//   V4L2_BUF_FLAG_TSTAMP_SRC_SOE       taken at the start of exposure: start = timestamp.
//   V4L2_BUF_FLAG_TSTAMP_SRC_EOF       taken when the last pixel arrived.  The first row began
//       exposing exposure + readout earlier.  Readout never exceeds the frame interval while
//       streaming, and an exposure we could not read back is bounded by the interval too,
//       so start >= EOF − exposure − interval (or EOF − 2·interval): a lower bound, which
//       can only call a fresh frame stale, never the reverse.
#pragma once

#include <cstdint>
#include <string>

#include "capture/capture.h"
#include "common/result.h"

namespace impasto::capture::v4l2 {

// What the backend knows about the stream apart from the buffer itself.
struct StreamTiming {
  double exposure_us = 0.0;       // read back from the device; 0 = unknown
  int64_t frame_interval_us = 0;  // longest interval seen or set (G_PARM); 0 = unknown
};

enum class Freshness {
  kFresh,     // exposure provably began at or after not_before
  kStale,     // it may have begun before: discard
  kUnusable,  // the timestamp cannot say (wrong clock, zero, in the future): fall back to requeue
};

struct FreshnessVerdict {
  Freshness freshness = Freshness::kUnusable;
  int64_t exposure_start_us = -1;  // the (lower-bound) estimate; -1 when unusable
  std::string start_source;        // "driver" (SOE) or "driver-eof"; empty when unusable
  std::string why;                 // for kUnusable: what was wrong with the timestamp
};

// `flags` and `timestamp_us` as DQBUF returned them (timeval converted to µs);
// `dequeued_at_us` the host steady clock just after DQBUF.  A timestamp later than the
// dequeue is on another clock, except that an end-of-frame stamp may run up to one frame
// interval ahead (drivers such as vivid stamp the frame's nominal end when they finish it).
FreshnessVerdict JudgeFreshness(uint32_t flags, int64_t timestamp_us, const StreamTiming& timing,
                                int64_t dequeued_at_us, int64_t not_before_us);

// Frames the driver skipped between two consecutive buffers (buf.sequence is a 32-bit
// counter that may wrap); 0 for the first frame (previous < 0).
int SequenceGap(int64_t previous_sequence, uint32_t sequence);

// The contract itself, as a check on a returned frame (tests, and a caller who wants to
// assert it): OK when the frame's exposure provably began at or after not_before_us, or
// when the backend said it used the requeue fallback (start unknown by construction).
// Otherwise kInternal naming `device` and the frame's sequence and times.
Status CheckFreshFrame(const FrameMeta& meta, int64_t not_before_us, const std::string& device);

}  // namespace impasto::capture::v4l2
