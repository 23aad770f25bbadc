// Tests of the libcamera backend's decisions (libcamera_controls.h) with no camera and no
// libcamera types: freshness, read-back tolerances, CSI-2 unpacking, format choice and the
// refusal of a camera that cannot hold its settings.
#include "capture/libcamera_controls.h"

#include <gtest/gtest.h>

#include <deque>

namespace impasto::capture::libcamera_logic {
namespace {

constexpr int64_t kLampOnUs = 5'000'000;  // host steady clock of the lamp switching on
constexpr int32_t kExposureUs = 10'000;
constexpr int64_t kFrameUs = 33'333;  // 30 fps

CompletedFrame Stamped(int64_t sensor_timestamp_us, int64_t sequence) {
  CompletedFrame f;
  f.sensor_timestamp_ns = sensor_timestamp_us * 1000;
  f.exposure_us = kExposureUs;
  f.frame_duration_us = kFrameUs;
  f.sequence = sequence;
  return f;
}

// The backend's loop: take completions in the order libcamera delivers them, discard the
// stale ones (counting them), return the index of the first fresh one.
struct Pick {
  int index = -1;
  int stale = 0;
};
Pick FirstFresh(const std::deque<CompletedFrame>& completed, int64_t not_before_us) {
  Pick p;
  for (size_t i = 0; i < completed.size(); ++i) {
    const FreshnessVerdict v = JudgeFreshness(completed[i], not_before_us, kExposureUs,
                                              RequeueGuardUs(kExposureUs, kFrameUs));
    if (v.fresh) {
      p.index = static_cast<int>(i);
      return p;
    }
    ++p.stale;
  }
  return p;
}

// The bug this backend had: requests queued at start and returned first in, first out, so a
// frame exposed before the lamp was lit but completed after it got the new lamp's label.
TEST(LibcameraFreshness, StaleRequestsCompletedAfterLampOnAreDiscardedNotReturnedFifo) {
  std::deque<CompletedFrame> completed = {
      // Sensor timestamps (read as start of readout) before and straddling lamp-on: both
      // began exposing before the lamp, though libcamera hands them over after it.
      Stamped(kLampOnUs - kFrameUs, 40),
      Stamped(kLampOnUs + kExposureUs / 2, 41),  // exposure from lamp-on − 5 ms
      Stamped(kLampOnUs + kFrameUs, 42),         // exposure from lamp-on + 23 ms: fresh
  };
  const Pick p = FirstFresh(completed, kLampOnUs);
  EXPECT_EQ(p.index, 2);  // FIFO would return 0
  EXPECT_EQ(p.stale, 2);
}

TEST(LibcameraFreshness, BoundaryIsExactToTheNanosecond) {
  // Fresh iff timestamp − exposure ≥ not_before: exactly at the bound is fresh, 1 ns early
  // is stale (floor division of ns to µs must not round it up).
  CompletedFrame at = Stamped(0, 1);
  at.sensor_timestamp_ns = (kLampOnUs + kExposureUs) * 1000;
  const FreshnessVerdict v = JudgeFreshness(at, kLampOnUs, kExposureUs, 0);
  EXPECT_TRUE(v.fresh);
  EXPECT_EQ(v.exposure_start_us, kLampOnUs);
  EXPECT_EQ(v.start_source, "driver");
  CompletedFrame early = at;
  *early.sensor_timestamp_ns -= 1;
  EXPECT_FALSE(JudgeFreshness(early, kLampOnUs, kExposureUs, 0).fresh);
}

TEST(LibcameraFreshness, UsesTheLongerOfAppliedAndRequestedExposure) {
  // Applied exposure 20 ms (a sensor that clamped upwards) moves the start 20 ms back.
  CompletedFrame f = Stamped(kLampOnUs + 15'000, 1);
  f.exposure_us = 20'000;
  const FreshnessVerdict v = JudgeFreshness(f, kLampOnUs, kExposureUs, 0);
  EXPECT_FALSE(v.fresh);
  EXPECT_EQ(v.exposure_start_us, kLampOnUs - 5'000);
}

TEST(LibcameraFreshness, WithoutTimestampOnlyRequestsQueuedAGuardAfterNotBeforeAreFresh) {
  const int64_t guard_us = RequeueGuardUs(kExposureUs, kFrameUs);
  EXPECT_EQ(guard_us, kExposureUs + 4 * kFrameUs);
  CompletedFrame f;
  f.queued_at_us = kLampOnUs + guard_us - 1;  // could hold a frame begun 1 µs before lamp-on
  FreshnessVerdict v = JudgeFreshness(f, kLampOnUs, kExposureUs, guard_us);
  EXPECT_FALSE(v.fresh);
  EXPECT_EQ(v.start_source, "requeue");
  EXPECT_EQ(v.exposure_start_us, -1);  // unknown, not guessed
  f.queued_at_us = kLampOnUs + guard_us;
  EXPECT_TRUE(JudgeFreshness(f, kLampOnUs, kExposureUs, guard_us).fresh);
}

TEST(LibcameraFreshness, RequeueGuardFallsBackToFourFramesOfQuarterSecond) {
  EXPECT_EQ(RequeueGuardUs(kExposureUs, std::nullopt), kExposureUs + 4 * 250'000);
  EXPECT_EQ(RequeueGuardUs(kExposureUs, 0), kExposureUs + 4 * 250'000);
}

TEST(LibcameraSequence, GapCountsSkippedFramesAndIgnoresRestarts) {
  EXPECT_EQ(SequenceGap(std::nullopt, 7), 0);
  EXPECT_EQ(SequenceGap(7, 8), 0);
  EXPECT_EQ(SequenceGap(7, 10), 2);
  EXPECT_EQ(SequenceGap(7, 3), 0);  // counter restarted (stop/start)
  EXPECT_EQ(SequenceGap(7, 7), 0);
}

FixedControls Requested() {
  FixedControls c;
  c.exposure_us = kExposureUs;
  c.analogue_gain = 2.0f;
  c.colour_gain_red = 1.5f;
  c.colour_gain_blue = 1.8f;
  c.send_colour_gains = true;
  return c;
}

AppliedControls Applied(int32_t exposure_us, float gain) {
  AppliedControls a;
  a.exposure_us = exposure_us;
  a.analogue_gain = gain;
  a.colour_gains = std::array<float, 2>{1.5f, 1.8f};
  return a;
}

TEST(LibcameraReadback, ExposureWithinTwoPercentOrOneLinePasses) {
  const double line_us = 30.0;
  // 2 % of 10 ms = 200 µs > one line: 9 801 passes, 9 799 fails.
  EXPECT_TRUE(CheckReadback(Requested(), Applied(9801, 2.0f), line_us, 5, "imx477").ok());
  const Status s = CheckReadback(Requested(), Applied(9799, 2.0f), line_us, 5, "imx477");
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error().code, ErrorCode::kDevice);
  EXPECT_EQ(s.error().where, "imx477");
  for (const char* part : {"frame 5", "ExposureTime", "9799", "10000"}) {
    EXPECT_NE(s.error().message.find(part), std::string::npos) << part << ": " << s.error().message;
  }
}

TEST(LibcameraReadback, ShortExposureMayBeOffByOneLine) {
  FixedControls c = Requested();
  c.exposure_us = 100;  // 2 % = 2 µs, far below a 31 µs line: the line bounds the error
  EXPECT_TRUE(CheckReadback(c, Applied(131, 2.0f), 31.0, 1, "cam").ok());
  EXPECT_FALSE(CheckReadback(c, Applied(132, 2.0f), 31.0, 1, "cam").ok());
}

TEST(LibcameraReadback, GainWithinTwoPercent) {
  EXPECT_TRUE(CheckReadback(Requested(), Applied(kExposureUs, 2.039f), 30.0, 1, "cam").ok());
  const Status s = CheckReadback(Requested(), Applied(kExposureUs, 2.05f), 30.0, 1, "cam");
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.error().message.find("AnalogueGain"), std::string::npos) << s.error().message;
  EXPECT_NE(s.error().message.find("2.05"), std::string::npos) << s.error().message;
}

TEST(LibcameraReadback, ColourGainsCheckedWhenSentAndReported) {
  AppliedControls a = Applied(kExposureUs, 2.0f);
  a.colour_gains = std::array<float, 2>{1.5f, 1.9f};  // blue 5.6 % off
  const Status s = CheckReadback(Requested(), a, 30.0, 1, "cam");
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.error().message.find("ColourGains[blue]"), std::string::npos) << s.error().message;
  FixedControls raw = Requested();
  raw.send_colour_gains = false;  // a raw stream on a camera without ColourGains
  EXPECT_TRUE(CheckReadback(raw, a, 30.0, 1, "cam").ok());
}

TEST(LibcameraReadback, MissingReadbackIsAnErrorNamingTheControl) {
  AppliedControls a = Applied(kExposureUs, 2.0f);
  a.exposure_us.reset();
  const Status s = CheckReadback(Requested(), a, 30.0, 9, "cam");
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.error().message.find("lacks ExposureTime"), std::string::npos);
}

TEST(LibcameraReadback, LineTimeBoundFromFrameDuration) {
  EXPECT_NEAR(LineTimeBoundUs(100'000, 3040), 100'000.0 / 3040, 1e-9);
  EXPECT_EQ(LineTimeBoundUs(std::nullopt, 3040), kFallbackLineUs);
  EXPECT_EQ(LineTimeBoundUs(100'000, 0), kFallbackLineUs);
}

std::vector<OfferedControl> Imx477Controls() {
  // Limits as a Raspberry Pi imx477 states them in its full-resolution mode (approximate).
  return {{"AeEnable", std::nullopt, std::nullopt, std::nullopt},
          {"ExposureTime", 114.0, 694'422'939.0, std::nullopt},
          {"AnalogueGain", 1.0, 22.26, std::nullopt},
          {"AwbEnable", std::nullopt, std::nullopt, std::nullopt},
          {"ColourGains", 0.0, 32.0, std::nullopt},
          {"SensorTimestamp", std::nullopt, std::nullopt, std::nullopt}};
}

std::vector<OfferedControl> Without(std::vector<OfferedControl> offered, const std::string& name) {
  std::erase_if(offered, [&](const OfferedControl& c) { return c.name == name; });
  return offered;
}

TEST(LibcameraControls, MissingRequiredControlIsRefusedByName) {
  for (const char* name : {"ExposureTime", "AnalogueGain", "AeEnable"}) {
    const Status s = CheckRequiredControls(Without(Imx477Controls(), name), true, "/base/imx477");
    ASSERT_FALSE(s.ok()) << name;
    EXPECT_EQ(s.error().code, ErrorCode::kUnsupported);
    EXPECT_EQ(s.error().where, "/base/imx477");
    EXPECT_NE(s.error().message.find(name), std::string::npos) << s.error().message;
  }
}

TEST(LibcameraControls, WhiteBalanceControlsRequiredOnlyForProcessedStreams) {
  const auto no_awb = Without(Imx477Controls(), "AwbEnable");
  EXPECT_TRUE(CheckRequiredControls(no_awb, /*raw_stream=*/true, "cam").ok());
  const Status s = CheckRequiredControls(no_awb, /*raw_stream=*/false, "cam");
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.error().message.find("AwbEnable"), std::string::npos);
}

TEST(LibcameraControls, ZeroSettingsResolveToStatedDefaultsOrTheBooths) {
  CaptureSettings zero;
  Result<FixedControls> f = ResolveFixedControls(zero, Imx477Controls(), false, "cam");
  ASSERT_TRUE(f.ok()) << f.error().ToString();
  EXPECT_EQ(f->exposure_us, kDefaultExposureUs);
  EXPECT_FLOAT_EQ(f->analogue_gain, 1.0f);
  EXPECT_FLOAT_EQ(f->colour_gain_red, 1.0f);  // unity, not the camera's choice
  EXPECT_FLOAT_EQ(f->colour_gain_blue, 1.0f);
  EXPECT_TRUE(f->send_awb_enable);
  EXPECT_TRUE(f->send_colour_gains);
  auto with_default = Imx477Controls();
  with_default[1].def = 20'000.0;
  f = ResolveFixedControls(zero, with_default, false, "cam");
  ASSERT_TRUE(f.ok());
  EXPECT_EQ(f->exposure_us, 20'000);
}

TEST(LibcameraControls, SettingsAreRoundedAndRangeChecked) {
  CaptureSettings s;
  s.exposure_us = 8333.6;
  s.analogue_gain = 4.0;
  s.colour_gain_red = 1.9;
  s.colour_gain_blue = 1.6;
  Result<FixedControls> f = ResolveFixedControls(s, Imx477Controls(), false, "cam");
  ASSERT_TRUE(f.ok()) << f.error().ToString();
  EXPECT_EQ(f->exposure_us, 8334);
  EXPECT_FLOAT_EQ(f->analogue_gain, 4.0f);
  EXPECT_FLOAT_EQ(f->colour_gain_red, 1.9f);
  EXPECT_FLOAT_EQ(f->colour_gain_blue, 1.6f);
  s.analogue_gain = 30.0;
  f = ResolveFixedControls(s, Imx477Controls(), false, "cam");
  ASSERT_FALSE(f.ok());
  EXPECT_EQ(f.error().code, ErrorCode::kOutOfRange);
  EXPECT_NE(f.error().message.find("AnalogueGain 30"), std::string::npos) << f.error().message;
  s.analogue_gain = 4.0;
  s.exposure_us = -1.0;
  EXPECT_EQ(ResolveFixedControls(s, Imx477Controls(), false, "cam").error().code,
            ErrorCode::kInvalidArgument);
}

TEST(LibcameraFormats, ParsesLibcameraBayerNames) {
  const auto f = ParseBayerFormat("SGRBG10_CSI2P");
  ASSERT_TRUE(f.has_value());
  EXPECT_EQ(f->order, BayerOrder::kGrbg);
  EXPECT_EQ(f->bits, 10);
  EXPECT_EQ(f->packing, BayerPacking::kCsi2);
  const auto g = ParseBayerFormat("SBGGR16");
  ASSERT_TRUE(g.has_value());
  EXPECT_EQ(g->order, BayerOrder::kBggr);
  EXPECT_EQ(g->bits, 16);
  EXPECT_EQ(g->packing, BayerPacking::kUnpacked);
  for (const char* no : {"BGR888", "SRGGB16_CSI2P", "SRGGB10_IPU3", "SRGGB14", "SXYZW8", "S"}) {
    EXPECT_FALSE(ParseBayerFormat(no).has_value()) << no;
  }
}

TEST(LibcameraFormats, RowBytesOfImx477FullWidth) {
  // 4056 px: RAW10 5 bytes per 4 px, RAW12 3 bytes per 2 px, unpacked 2 bytes per px.
  EXPECT_EQ(BayerRowBytes({BayerOrder::kBggr, 10, BayerPacking::kCsi2}, 4056), 5070u);
  EXPECT_EQ(BayerRowBytes({BayerOrder::kBggr, 12, BayerPacking::kCsi2}, 4056), 6084u);
  EXPECT_EQ(BayerRowBytes({BayerOrder::kBggr, 12, BayerPacking::kUnpacked}, 4056), 8112u);
  EXPECT_EQ(BayerRowBytes({BayerOrder::kBggr, 10, BayerPacking::kCsi2}, 6), 10u);  // partial group
}

TEST(LibcameraFormats, ChoosesDeepestRawWhenPreferredElseProcessed) {
  const std::vector<std::string> raw = {"SBGGR10_CSI2P", "SBGGR12_CSI2P", "SBGGR12", "SBGGR8"};
  const std::vector<std::string> processed = {"YUYV", "XRGB8888", "RGB888", "BGR888"};
  Result<StreamChoice> c = ChooseStreamFormat(true, raw, processed, "cam");
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->format, "SBGGR12");
  EXPECT_TRUE(c->raw);
  c = ChooseStreamFormat(false, raw, processed, "cam");
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->format, "BGR888");
  EXPECT_FALSE(c->raw);
  // Only formats the backend cannot unpack on the raw side: processed after all.
  c = ChooseStreamFormat(true, {"SRGGB10_IPU3", "SRGGB14_CSI2P"}, {"YUYV"}, "cam");
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->format, "YUYV");
  // Processed preferred but none convertible: raw still serves.
  c = ChooseStreamFormat(false, {"SRGGB10_CSI2P"}, {"NV12"}, "cam");
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->format, "SRGGB10_CSI2P");
  c = ChooseStreamFormat(true, {}, {"NV12", "MJPEG"}, "cam");
  ASSERT_FALSE(c.ok());
  EXPECT_EQ(c.error().code, ErrorCode::kUnsupported);
  EXPECT_NE(c.error().message.find("NV12, MJPEG"), std::string::npos) << c.error().message;
}

TEST(LibcameraUnpack, Csi2Raw10HandComputedGroup) {
  // Samples 0..3 = (byte_k << 2) | bits 2k+1..2k of byte 4; byte 4 = 0b11'10'01'00.
  const std::vector<uint8_t> group = {0xAB, 0xCD, 0xEF, 0x12, 0xE4};
  const auto out = UnpackBayer(group, 4, 1, 5, {BayerOrder::kRggb, 10, BayerPacking::kCsi2});
  ASSERT_TRUE(out.ok()) << out.error().ToString();
  EXPECT_EQ(*out, (std::vector<uint16_t>{0xAB * 4 + 0, 0xCD * 4 + 1, 0xEF * 4 + 2, 0x12 * 4 + 3}));
  EXPECT_EQ(*out, (std::vector<uint16_t>{684, 821, 958, 75}));
}

TEST(LibcameraUnpack, Csi2Raw12HandComputedGroup) {
  // Samples 0..1 = (byte_k << 4) | nibble k of byte 2: 0xABE, 0xCD5.
  const std::vector<uint8_t> group = {0xAB, 0xCD, 0x5E};
  const auto out = UnpackBayer(group, 2, 1, 3, {BayerOrder::kRggb, 12, BayerPacking::kCsi2});
  ASSERT_TRUE(out.ok()) << out.error().ToString();
  EXPECT_EQ(*out, (std::vector<uint16_t>{2750, 3285}));
}

// Sample (x, y) = (97 x + 311 y + 5) mod 2^bits: every bit position varies across the frame.
uint16_t ClosedForm(int x, int y, int bits) {
  return static_cast<uint16_t>((97 * x + 311 * y + 5) % (1 << bits));
}

TEST(LibcameraUnpack, Csi2Raw10FrameWithStridePaddingMatchesClosedForm) {
  constexpr int kW = 12, kH = 3;
  constexpr size_t kStride = 20;  // 15 bytes of samples + 5 of padding, filled with 0xFF
  std::vector<uint8_t> buf(kStride * kH, 0xFF);
  for (int y = 0; y < kH; ++y) {
    for (int x = 0; x < kW; ++x) {
      uint8_t* group = buf.data() + y * kStride + (x / 4) * 5;
      const uint16_t v = ClosedForm(x, y, 10);
      group[x % 4] = static_cast<uint8_t>(v >> 2);
      if (x % 4 == 0) group[4] = 0;
      group[4] |= static_cast<uint8_t>((v & 3) << (2 * (x % 4)));
    }
  }
  const auto out = UnpackBayer(buf, kW, kH, kStride, {BayerOrder::kRggb, 10, BayerPacking::kCsi2});
  ASSERT_TRUE(out.ok()) << out.error().ToString();
  for (int y = 0; y < kH; ++y) {
    for (int x = 0; x < kW; ++x) {
      EXPECT_EQ((*out)[y * kW + x], ClosedForm(x, y, 10)) << x << "," << y;
    }
  }
}

TEST(LibcameraUnpack, Csi2Raw12FrameMatchesClosedForm) {
  constexpr int kW = 6, kH = 2;
  constexpr size_t kStride = 9;
  std::vector<uint8_t> buf(kStride * kH, 0);
  for (int y = 0; y < kH; ++y) {
    for (int x = 0; x < kW; ++x) {
      uint8_t* group = buf.data() + y * kStride + (x / 2) * 3;
      const uint16_t v = ClosedForm(x, y, 12);
      group[x % 2] = static_cast<uint8_t>(v >> 4);
      group[2] |= static_cast<uint8_t>((v & 0xF) << (4 * (x % 2)));
    }
  }
  const auto out = UnpackBayer(buf, kW, kH, kStride, {BayerOrder::kRggb, 12, BayerPacking::kCsi2});
  ASSERT_TRUE(out.ok()) << out.error().ToString();
  for (int y = 0; y < kH; ++y) {
    for (int x = 0; x < kW; ++x) {
      EXPECT_EQ((*out)[y * kW + x], ClosedForm(x, y, 12)) << x << "," << y;
    }
  }
}

TEST(LibcameraUnpack, ShortBufferAndOverDepthSamplesAreRefused) {
  const BayerFormat raw10{BayerOrder::kRggb, 10, BayerPacking::kCsi2};
  EXPECT_EQ(UnpackBayer(std::vector<uint8_t>(9), 4, 2, 5, raw10).error().code,
            ErrorCode::kOutOfRange);
  EXPECT_EQ(UnpackBayer(std::vector<uint8_t>(10), 4, 2, 4, raw10).error().code,
            ErrorCode::kInvalidArgument);  // stride shorter than a row
  // Unpacked 10-bit: 0x0400 = 1024 does not fit 10 bits (an MSB-aligned driver's data).
  const std::vector<uint8_t> words = {0xFF, 0x03, 0x00, 0x04};
  EXPECT_EQ(UnpackBayer(words, 2, 1, 4, {BayerOrder::kRggb, 10, BayerPacking::kUnpacked})
                .error().code,
            ErrorCode::kOutOfRange);
}

TEST(LibcameraRaw, PackedRaw10FlatColourDemosaicsToThatColour) {
  // A flat RGGB mosaic R = 1023, G = 512, B = 64, CSI-2 packed: the interior (away from
  // OpenCV's border estimate) must come out as those codes widened to 16 bits, each in its
  // own channel; a wrong order or a wrong unpack would swap or garble them.
  constexpr int kW = 8, kH = 8;
  const size_t stride = BayerRowBytes({BayerOrder::kRggb, 10, BayerPacking::kCsi2}, kW);
  std::vector<uint8_t> buf(stride * kH, 0);
  for (int y = 0; y < kH; ++y) {
    for (int x = 0; x < kW; ++x) {
      const uint16_t v = (y % 2 == 0) ? (x % 2 == 0 ? 1023 : 512) : (x % 2 == 0 ? 512 : 64);
      uint8_t* group = buf.data() + y * stride + (x / 4) * 5;
      group[x % 4] = static_cast<uint8_t>(v >> 2);
      group[4] |= static_cast<uint8_t>((v & 3) << (2 * (x % 4)));
    }
  }
  const auto rgb =
      RawFrameToRgb16(buf, kW, kH, stride, {BayerOrder::kRggb, 10, BayerPacking::kCsi2});
  ASSERT_TRUE(rgb.ok()) << rgb.error().ToString();
  for (int y = 2; y < kH - 2; ++y) {
    for (int x = 2; x < kW - 2; ++x) {
      EXPECT_EQ(rgb->at(x, y, 0), WidenTo16(1023, 10)) << x << "," << y;
      EXPECT_EQ(rgb->at(x, y, 1), WidenTo16(512, 10)) << x << "," << y;
      EXPECT_EQ(rgb->at(x, y, 2), WidenTo16(64, 10)) << x << "," << y;
    }
  }
}

}  // namespace
}  // namespace impasto::capture::libcamera_logic
