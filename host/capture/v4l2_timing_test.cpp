// The V4L2 freshness decision without a device: buffers described by hand (flags as
// <linux/videodev2.h> defines them, timestamps in host steady-clock µs) against the
// fresh-frame contract of capture.h.  Times below are arbitrary but realistic: a 30 fps
// stream (33 333 µs per frame) and a lamp switched on at t = 10 s.
#include "capture/v4l2_timing.h"

#include <gtest/gtest.h>
#include <linux/videodev2.h>

namespace impasto::capture::v4l2 {
namespace {

constexpr uint32_t kSoe = V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC | V4L2_BUF_FLAG_TSTAMP_SRC_SOE;
constexpr uint32_t kEof = V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC | V4L2_BUF_FLAG_TSTAMP_SRC_EOF;
constexpr int64_t kLampOnUs = 10'000'000;
constexpr int64_t kFrameUs = 33'333;

StreamTiming Timing(double exposure_us) { return {exposure_us, kFrameUs}; }

TEST(JudgeFreshness, StartOfExposureStampIsTheStartItself) {
  // Exposure began 1 µs after the lamp: fresh, start = the stamp.
  auto v = JudgeFreshness(kSoe, kLampOnUs + 1, Timing(0), kLampOnUs + 50'000, kLampOnUs);
  EXPECT_EQ(v.freshness, Freshness::kFresh);
  EXPECT_EQ(v.exposure_start_us, kLampOnUs + 1);
  EXPECT_EQ(v.start_source, "driver");
  // Exactly at not_before is fresh ("at or after"); 1 µs before is stale.
  EXPECT_EQ(JudgeFreshness(kSoe, kLampOnUs, Timing(0), kLampOnUs + 1, kLampOnUs).freshness,
            Freshness::kFresh);
  EXPECT_EQ(JudgeFreshness(kSoe, kLampOnUs - 1, Timing(0), kLampOnUs + 1, kLampOnUs).freshness,
            Freshness::kStale);
}

TEST(JudgeFreshness, EndOfFrameStampSubtractsExposureAndOneFrameOfReadout) {
  // 5 ms exposure: start bound = EOF − 5000 − 33 333.
  const int64_t eof = kLampOnUs + 38'333;
  auto v = JudgeFreshness(kEof, eof, Timing(5000), eof + 100, kLampOnUs);
  EXPECT_EQ(v.freshness, Freshness::kFresh);
  EXPECT_EQ(v.exposure_start_us, kLampOnUs);
  EXPECT_EQ(v.start_source, "driver-eof");
  // One µs earlier and the first row may have started before the lamp.
  EXPECT_EQ(JudgeFreshness(kEof, eof - 1, Timing(5000), eof + 100, kLampOnUs).freshness,
            Freshness::kStale);
  // Exposure unknown (no control): bounded by a frame interval, so 2 frames back.
  auto unknown = JudgeFreshness(kEof, eof, Timing(0), eof + 100, kLampOnUs);
  EXPECT_EQ(unknown.freshness, Freshness::kStale);
  EXPECT_EQ(unknown.exposure_start_us, eof - 2 * kFrameUs);
  EXPECT_EQ(JudgeFreshness(kEof, kLampOnUs + 2 * kFrameUs, Timing(0), eof + kFrameUs, kLampOnUs)
                .freshness,
            Freshness::kFresh);
}

TEST(JudgeFreshness, TimestampsItCannotTrustAreUnusableNotGuessed) {
  // Not CLOCK_MONOTONIC: COPY (m2m) and UNKNOWN.
  for (uint32_t clock : {V4L2_BUF_FLAG_TIMESTAMP_COPY, V4L2_BUF_FLAG_TIMESTAMP_UNKNOWN}) {
    auto v = JudgeFreshness(clock | V4L2_BUF_FLAG_TSTAMP_SRC_SOE, kLampOnUs + 5, Timing(0),
                            kLampOnUs + 10, kLampOnUs);
    EXPECT_EQ(v.freshness, Freshness::kUnusable) << clock;
    EXPECT_EQ(v.exposure_start_us, -1);
    EXPECT_NE(v.why.find("MONOTONIC"), std::string::npos) << v.why;
  }
  EXPECT_EQ(JudgeFreshness(kSoe, 0, Timing(0), kLampOnUs, kLampOnUs).freshness,
            Freshness::kUnusable);
  // A start-of-exposure stamp after the dequeue is another clock (e.g. CLOCK_REALTIME).
  auto future = JudgeFreshness(kSoe, kLampOnUs + 2, Timing(0), kLampOnUs + 1, kLampOnUs);
  EXPECT_EQ(future.freshness, Freshness::kUnusable);
  EXPECT_NE(future.why.find("after the frame was dequeued"), std::string::npos) << future.why;
  // An end-of-frame stamp may lead the dequeue by up to one interval (nominal frame end)...
  EXPECT_NE(JudgeFreshness(kEof, kLampOnUs + kFrameUs, Timing(0), kLampOnUs, 0).freshness,
            Freshness::kUnusable);
  // ...but not by more, and without a known interval it bounds nothing.
  EXPECT_EQ(JudgeFreshness(kEof, kLampOnUs + kFrameUs + 1, Timing(0), kLampOnUs, 0).freshness,
            Freshness::kUnusable);
  EXPECT_EQ(JudgeFreshness(kEof, kLampOnUs, {0.0, 0}, kLampOnUs + 10, 0).freshness,
            Freshness::kUnusable);
}

// The regression this contract exists for: the transitional Capture() returned whatever
// DQBUF gave first — a buffer exposed under the previous lamp but dequeued after lamp-on.
// Its own timestamp says so; the freshness decision must discard it and the contract check
// must fail a frame labelled with it.
TEST(FreshFrameContract, AStaleBufferDequeuedAfterLampOnFailsTheContract) {
  const int64_t exposed_at = kLampOnUs - 20'000;   // began under the previous lamp
  const int64_t dequeued_at = kLampOnUs + 15'000;  // but handed over after lamp-on
  auto v = JudgeFreshness(kSoe, exposed_at, Timing(0), dequeued_at, kLampOnUs);
  EXPECT_EQ(v.freshness, Freshness::kStale);

  FrameMeta returned_anyway;  // what the old wrapper would have labelled "lamp on"
  returned_anyway.sequence = 41;
  returned_anyway.exposure_start_us = exposed_at;
  returned_anyway.timestamp_us = exposed_at;
  returned_anyway.start_source = "driver";
  Status s = CheckFreshFrame(returned_anyway, kLampOnUs, "/dev/video0");
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error().where, "/dev/video0");
  EXPECT_NE(s.error().message.find("frame 41"), std::string::npos) << s.error().message;
  EXPECT_NE(s.error().message.find("20000 us before"), std::string::npos) << s.error().message;

  FrameMeta fresh = returned_anyway;
  fresh.exposure_start_us = kLampOnUs + 1;
  EXPECT_TRUE(CheckFreshFrame(fresh, kLampOnUs, "/dev/video0").ok());
  // A frame with no start at all is not fresh unless the backend says it requeued.
  FrameMeta unknown;
  EXPECT_FALSE(CheckFreshFrame(unknown, kLampOnUs, "/dev/video0").ok());
  unknown.start_source = "requeue";
  EXPECT_TRUE(CheckFreshFrame(unknown, kLampOnUs, "/dev/video0").ok());
}

TEST(SequenceGap, CountsSkippedFramesAcrossTheWrap) {
  EXPECT_EQ(SequenceGap(-1, 7), 0);  // first frame
  EXPECT_EQ(SequenceGap(7, 8), 0);
  EXPECT_EQ(SequenceGap(7, 10), 2);
  EXPECT_EQ(SequenceGap(0xffffffffLL, 1), 1);  // wrapped: 0 was skipped
  EXPECT_EQ(SequenceGap(9, 9), 0);             // repeated number: no gap
  EXPECT_EQ(SequenceGap(9, 3), 0);             // went backwards (stream restarted)
}

}  // namespace
}  // namespace impasto::capture::v4l2
