// Pixel conversions against closed forms: BT.601 limited-range YCbCr (ITU-R BT.601-7) decoded
// by hand for chosen codes, and the textbook forward matrix (Jack, "Video Demystified",
// 8-bit BT.601: Y = 16 + 65.481 R' + 128.553 G' + 24.966 B', …) as an outside reference.
#include "capture/pixel_convert.h"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <vector>

namespace impasto::capture {
namespace {

std::vector<uint8_t> Yuyv(std::initializer_list<uint8_t> bytes) { return bytes; }

TEST(YuyvToRgb16, HandComputedBt601Codes) {
  // Four pixel pairs: (Y0 Cb Y1 Cr).
  //  235/128/128 -> E'Y = 219/219 = 1, no chroma: white 65535.
  //  16/128/128  -> black 0.
  //  126/128/128 -> E'Y = 110/219 = 0.5022831 -> 0.5022831·65535 = 32917.2 -> 32917 (grey).
  //  81/90/240 (BT.601 "red"): E'Y = 65/219 = 0.2968037, E'Cr = 112/224 = 0.5,
  //    E'Cb = −38/224 = −0.1696429; R' = E'Y + 1.402·E'Cr = 0.9978037 -> 65391;
  //    B' = E'Y + 1.772·E'Cb = −0.0038 -> clamped 0; G' = (E'Y − .299R' − .114B')/.587
  //    = −0.0019 -> clamped 0.
  const auto data = Yuyv({235, 128, 16, 128, 126, 128, 126, 128, 81, 90, 81, 240});
  auto img = YuyvToRgb16(data, 6, 1, 12);
  ASSERT_TRUE(img.ok()) << img.error().ToString();
  ASSERT_EQ(img->channels(), 3);
  // Exact up to the final rounding: tolerance 1 code value (of 65535).
  const int expected[6][3] = {{65535, 65535, 65535}, {0, 0, 0},         {32917, 32917, 32917},
                              {32917, 32917, 32917}, {65391, 0, 0},     {65391, 0, 0}};
  for (int x = 0; x < 6; ++x) {
    for (int c = 0; c < 3; ++c) {
      EXPECT_NEAR(img->at(x, 0, c), expected[x][c], 1) << "pixel " << x << " channel " << c;
    }
  }
}

TEST(YuyvToRgb16, InvertsTheTextbookForwardMatrix) {
  // Encode interior R'G'B' colours with the published 8-bit forward matrix, round to bytes,
  // decode.  Half a code of rounding on Y (1/219), Cb and Cr (1/224 each) bounds the error by
  // 0.5/219 + 1.772·0.5/224 = 0.00624 of full scale for B' (the worst channel): 410 codes.
  std::vector<uint8_t> data;
  std::vector<std::array<double, 3>> rgb;
  for (double r : {0.1, 0.45, 0.8})
    for (double g : {0.15, 0.5, 0.85})
      for (double b : {0.2, 0.55, 0.9}) {
        const double y = 16 + 65.481 * r + 128.553 * g + 24.966 * b;
        const double cb = 128 - 37.797 * r - 74.203 * g + 112.0 * b;
        const double cr = 128 + 112.0 * r - 93.786 * g - 18.214 * b;
        auto q = [](double v) { return static_cast<uint8_t>(std::lround(v)); };
        // Both pixels of the pair get the same colour, so 4:2:2 sharing loses nothing.
        data.insert(data.end(), {q(y), q(cb), q(y), q(cr)});
        rgb.push_back({r, g, b});
        rgb.push_back({r, g, b});
      }
  const int width = static_cast<int>(rgb.size());
  auto img = YuyvToRgb16(data, width, 1, data.size());
  ASSERT_TRUE(img.ok()) << img.error().ToString();
  for (int x = 0; x < width; ++x)
    for (int c = 0; c < 3; ++c)
      EXPECT_NEAR(img->at(x, 0, c), rgb[x][c] * 65535.0, 410) << "pixel " << x << " ch " << c;
}

TEST(YuyvToRgb16, HonoursRowStrideAndSharesChromaWithinAPair) {
  // 2x2 frame with 4 bytes of row padding (stride 8).  Row 0: black then white under one
  // neutral chroma pair; row 1 white then black.  Padding bytes are 0xAA and must be ignored.
  const auto data = Yuyv({16, 128, 235, 128, 0xAA, 0xAA, 0xAA, 0xAA, 235, 128, 16, 128});
  auto img = YuyvToRgb16(data, 2, 2, 8);
  ASSERT_TRUE(img.ok()) << img.error().ToString();
  EXPECT_EQ(img->at(0, 0, 1), 0);
  EXPECT_EQ(img->at(1, 0, 1), 65535);
  EXPECT_EQ(img->at(0, 1, 1), 65535);
  EXPECT_EQ(img->at(1, 1, 1), 0);
}

TEST(YuyvToRgb16, RejectsOddWidthShortBufferAndShortStride) {
  const std::vector<uint8_t> data(16, 128);
  auto odd = YuyvToRgb16(data, 3, 1, 8);
  ASSERT_FALSE(odd.ok());
  EXPECT_NE(odd.error().message.find("odd"), std::string::npos) << odd.error().ToString();
  auto shortbuf = YuyvToRgb16(data, 4, 3, 8);  // needs 24 bytes
  ASSERT_FALSE(shortbuf.ok());
  EXPECT_NE(shortbuf.error().message.find("needs 24"), std::string::npos)
      << shortbuf.error().ToString();
  auto stride = YuyvToRgb16(data, 4, 1, 6);
  ASSERT_FALSE(stride.ok());
  EXPECT_EQ(stride.error().where, "YUYV");
}

TEST(Rgb24ToRgb16, ScalesBy257AndSwapsBgr) {
  // x·257 maps 0 -> 0, 1 -> 257, 128 -> 32896, 255 -> 65535 exactly.
  const std::vector<uint8_t> data = {255, 128, 1, 0, 10, 20};
  auto rgb = Rgb24ToRgb16(data, 2, 1, 6, /*bgr=*/false);
  ASSERT_TRUE(rgb.ok());
  EXPECT_EQ(rgb->at(0, 0, 0), 65535);
  EXPECT_EQ(rgb->at(0, 0, 1), 32896);
  EXPECT_EQ(rgb->at(0, 0, 2), 257);
  EXPECT_EQ(rgb->at(1, 0, 2), 20 * 257);
  auto bgr = Rgb24ToRgb16(data, 2, 1, 6, /*bgr=*/true);
  ASSERT_TRUE(bgr.ok());
  EXPECT_EQ(bgr->at(0, 0, 0), 257);    // byte 2 is red in B,G,R order
  EXPECT_EQ(bgr->at(0, 0, 2), 65535);  // byte 0 is blue
  EXPECT_FALSE(Rgb24ToRgb16(data, 3, 1, 9, false).ok());  // 9 bytes needed, 6 given
}

// A mosaic of a flat colour (r, g, b) in `order`, `bits` per sample, row stride padded by
// 4 bytes of 0xEE (which a correct converter never reads as samples).
std::vector<uint8_t> FlatMosaic(BayerOrder order, int bits, int width, int height,
                                size_t stride, std::array<uint32_t, 3> rgb) {
  // Channel index (0 R, 1 G, 2 B) at (x % 2, y % 2) for each layout's top-left tile.
  static constexpr int kTile[4][2][2] = {
      {{0, 1}, {1, 2}},  // RGGB: row 0 R G, row 1 G B
      {{1, 0}, {2, 1}},  // GRBG
      {{1, 2}, {0, 1}},  // GBRG
      {{2, 1}, {1, 0}},  // BGGR
  };
  const int layout = static_cast<int>(order);
  std::vector<uint8_t> data(stride * height, 0xEE);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      const uint32_t v = rgb[kTile[layout][y % 2][x % 2]];
      uint8_t* p = data.data() + stride * y + (bits == 8 ? x : 2 * x);
      p[0] = static_cast<uint8_t>(v & 0xff);
      if (bits != 8) p[1] = static_cast<uint8_t>(v >> 8);
    }
  return data;
}

TEST(WidenTo16, MapsZeroAndFullScaleExactlyAndStaysWithinOneCodeOfTheRatio) {
  for (int bits : {8, 10, 12, 16}) {
    const uint32_t full = (1u << bits) - 1;
    EXPECT_EQ(WidenTo16(0, bits), 0) << bits;
    EXPECT_EQ(WidenTo16(full, bits), 65535) << bits;
    // Against the exact ratio v·65535/full: bit replication is within 1 code everywhere.
    for (uint32_t v = 0; v <= full; v += (bits == 16 ? 257 : 1))
      ASSERT_NEAR(WidenTo16(v, bits), v * 65535.0 / full, 1.0) << bits << "-bit code " << v;
  }
  EXPECT_EQ(WidenTo16(128, 8), 128 * 257);  // the same x·257 as Rgb24ToRgb16
  EXPECT_EQ(WidenTo16(512, 10), (512 << 6) | (512 >> 4));
}

// A flat colour must demosaic to itself at every pixel (bilinear interpolation of a constant
// is that constant), so a wrong layout mapping — R and B swapped, G sampled at R sites —
// shows at once.  Tolerance 0: every interpolated value is a mean of equal codes.
TEST(BayerToRgb16, FlatColourSurvivesEveryLayoutAndDepth) {
  const std::array<uint32_t, 3> rgb8 = {40, 120, 200};
  for (BayerOrder order : {BayerOrder::kRggb, BayerOrder::kGrbg, BayerOrder::kGbrg,
                           BayerOrder::kBggr}) {
    for (int bits : {8, 10, 12, 16}) {
      const uint32_t full = (1u << bits) - 1;
      std::array<uint32_t, 3> rgb;
      for (int c = 0; c < 3; ++c) rgb[c] = rgb8[c] * full / 255;
      const int width = 8, height = 6;
      const size_t stride = width * (bits == 8 ? 1 : 2) + 4;
      const auto data = FlatMosaic(order, bits, width, height, stride, rgb);
      auto img = BayerToRgb16(data, width, height, stride, order, bits);
      ASSERT_TRUE(img.ok()) << img.error().ToString();
      ASSERT_EQ(img->channels(), 3);
      for (int y = 0; y < height; ++y)
        for (int x = 0; x < width; ++x)
          for (int c = 0; c < 3; ++c)
            ASSERT_EQ(img->at(x, y, c), WidenTo16(rgb[c], bits))
                << "layout " << static_cast<int>(order) << ", " << bits << "-bit, pixel (" << x
                << ", " << y << ") channel " << c;
    }
  }
}

TEST(BayerToRgb16, RefusesOddSizesCodesAboveFullScaleAndUnknownDepths) {
  const std::vector<uint8_t> data(64, 0);
  auto odd = BayerToRgb16(data, 3, 2, 3, BayerOrder::kRggb, 8);
  ASSERT_FALSE(odd.ok());
  EXPECT_NE(odd.error().message.find("2x2"), std::string::npos) << odd.error().ToString();
  // 10-bit sample 0x0400 = 1024 > 1023 at pixel (1, 0).
  std::vector<uint8_t> high(16, 0);
  high[2] = 0x00;
  high[3] = 0x04;
  auto over = BayerToRgb16(high, 2, 2, 4, BayerOrder::kRggb, 10);
  ASSERT_FALSE(over.ok());
  EXPECT_EQ(over.error().code, ErrorCode::kOutOfRange);
  EXPECT_NE(over.error().message.find("(1, 0)"), std::string::npos) << over.error().ToString();
  auto depth = BayerToRgb16(data, 2, 2, 2, BayerOrder::kRggb, 14);
  ASSERT_FALSE(depth.ok());
  EXPECT_EQ(depth.error().code, ErrorCode::kUnsupported);
  auto shortbuf = BayerToRgb16(data, 8, 8, 16, BayerOrder::kRggb, 16);  // needs 128 bytes
  ASSERT_FALSE(shortbuf.ok());
  EXPECT_EQ(shortbuf.error().code, ErrorCode::kOutOfRange);
}

}  // namespace
}  // namespace impasto::capture
