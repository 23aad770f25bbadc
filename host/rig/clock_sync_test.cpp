// Clock sync against a synthetic MCU clock whose offset, rate error and wrap are known in
// closed form: host_us = h0 + ticks_since_start / (1 + ppm*1e-6).
#include "rig/clock_sync.h"

#include <gtest/gtest.h>

#include <cmath>

namespace impasto::rig {
namespace {

TEST(ClockSync, ExtendUnwrapsAcrossTheThirtyTwoBitBoundary) {
  ClockSync c;
  c.AddSample(0, 100, 0xFFFFFF00u);
  EXPECT_EQ(c.Extend(0x00000100u), int64_t{0x100000100});
  EXPECT_EQ(c.Extend(0xFFFFFE00u), int64_t{0xFFFFFE00});
}

TEST(ClockSync, RecoversOffsetAndRateWithinTheRoundTripBound) {
  const double ppm = 50.0;  // a fast MCU crystal, within a typical +-100 ppm part
  const int64_t h0 = 1'000'000'000;
  const uint32_t t0 = 0xFFF00000u;  // wraps during the run
  ClockSync c;
  for (int i = 0; i < 32; ++i) {
    int64_t host_mid = h0 + i * 250'000;  // a heartbeat every 250 ms
    double ticks = static_cast<double>(host_mid - h0) * (1.0 + ppm * 1e-6);
    uint32_t mcu = t0 + static_cast<uint32_t>(std::llround(ticks));
    int64_t rtt = (i % 5 == 0) ? 20'000 : 400;  // every 5th trip is slow (queued)
    // The slow trips' MCU read happens late in the trip: their midpoint is off by +9.8 ms.
    int64_t skew = (i % 5 == 0) ? 9'800 : 0;
    c.AddSample(host_mid - rtt / 2 - skew, host_mid + rtt / 2 - skew, mcu);
  }
  // 50 ppm over the 7.75 s window is 388 us of drift: the fitted rate must see it.
  EXPECT_NEAR(c.RateErrorPpm(), ppm, 5.0);  // 5 ppm: rounding of ticks over 7.75 s
  // Predict 1 s past the last sample; error bound = half the best RTT (200 us) + 5 ppm * 1 s.
  int64_t host = h0 + 31 * 250'000 + 1'000'000;
  uint32_t mcu = t0 + static_cast<uint32_t>(std::llround(
                          static_cast<double>(host - h0) * (1.0 + ppm * 1e-6)));
  auto predicted = c.ToHostUs(mcu);
  ASSERT_TRUE(predicted.has_value());
  EXPECT_NEAR(static_cast<double>(*predicted), static_cast<double>(host), 205.0);
  EXPECT_EQ(c.UncertaintyUs(), 200);
}

TEST(ClockSync, NoSamplesMeansNoMapping) {
  ClockSync c;
  EXPECT_FALSE(c.ToHostUs(5).has_value());
  EXPECT_EQ(c.RateErrorPpm(), 0.0);
}

}  // namespace
}  // namespace impasto::rig
