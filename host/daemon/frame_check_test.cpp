// Frame checks against closed-form statistics of synthetic frames.
#include "daemon/frame_check.h"

#include <gtest/gtest.h>

namespace impasto::daemon {
namespace {

FrameLimits Limits() {
  FrameLimits l;
  l.width_px = 10;
  l.height_px = 10;
  l.black_level = 512.0;
  l.white_level = 16383.0;  // 14-bit sensor
  return l;
}

// Half the samples at black, half at black + range/2: mean above black is exactly 1/4.
TEST(FrameCheck, StatisticsMatchTheClosedForm) {
  const FrameLimits l = Limits();
  imaging::ImageU16 f(10, 10, 3, 512);
  const uint16_t half = static_cast<uint16_t>(512 + (16383 - 512) / 2);
  for (size_t i = 0; i < f.sample_count(); i += 2) f.data()[i] = half;
  const FrameStats s = MeasureFrame(f, l);
  EXPECT_NEAR(s.mean_above_black_fraction, 0.25, 1.0 / (16383 - 512));  // one code of rounding
  EXPECT_EQ(s.saturated_fraction, 0.0);
  EXPECT_TRUE(CheckFrame(f, l, false, "frame 1 (lamp TOP)").ok());
}

TEST(FrameCheck, ClippedFrameFailsNamingTheFrameAtTheLimitNotBelow) {
  FrameLimits l = Limits();
  imaging::ImageU16 f(10, 10, 3, 4000);
  // 3 of 300 samples (1 %) at the white level: exactly the limit, accepted.
  for (int i = 0; i < 3; ++i) f.data()[i] = 16383;
  EXPECT_TRUE(CheckFrame(f, l, false, "frame 2 (lamp AZ000)").ok());
  f.data()[3] = static_cast<uint16_t>(0.98 * 16383 + 1);  // the estimator's clip threshold
  const Status s = CheckFrame(f, l, false, "frame 2 (lamp AZ000)");
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error().where, "frame 2 (lamp AZ000)");
  EXPECT_NE(s.error().message.find("clipped"), std::string::npos);
}

TEST(FrameCheck, UnlitLampFrameAndLitDarkFrameAndWrongSizeAreRefused) {
  const FrameLimits l = Limits();
  imaging::ImageU16 black(10, 10, 3, 520);  // 8 codes above black: 0.05 % of the range
  EXPECT_NE(CheckFrame(black, l, false, "frame 3 (lamp AZ045)").error().message.find("too dark"),
            std::string::npos);
  EXPECT_TRUE(CheckFrame(black, l, true, "frame 10 (dark)").ok());
  imaging::ImageU16 lit(10, 10, 3, 6000);
  EXPECT_NE(CheckFrame(lit, l, true, "frame 10 (dark)").error().message.find("not dark"),
            std::string::npos);
  imaging::ImageU16 small(8, 10, 3, 6000);
  const Status s = CheckFrame(small, l, false, "frame 4 (lamp AZ090)");
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error().where, "frame 4 (lamp AZ090)");
  EXPECT_NE(s.error().message.find("8x10"), std::string::npos);
}

}  // namespace
}  // namespace impasto::daemon
