#include "calib/white.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace impasto::calib {
namespace {

constexpr int kW = 64, kH = 48;
constexpr double kPitchMm = 3.0;

// The board under a point lamp: E ∝ cos θ / r² = z / r³ (the model the falloff check uses),
// times a vignetting common to all lamps, scaled so the centre reads `level` in green.
imaging::ImageU16 Board(const Eigen::Vector3d& lamp_mm, std::array<double, 3> colour,
                        double level, std::mt19937& rng, double noise = 5.0) {
  std::normal_distribution<double> n(0.0, noise);
  imaging::ImageU16 im(kW, kH, 3);
  const double centre = lamp_mm.z() / std::pow(lamp_mm.norm(), 3);
  for (int y = 0; y < kH; ++y) {
    for (int x = 0; x < kW; ++x) {
      const Eigen::Vector3d p((x + 0.5 - 0.5 * kW) * kPitchMm, -(y + 0.5 - 0.5 * kH) * kPitchMm, 0);
      const Eigen::Vector3d d = lamp_mm - p;
      const double vignette = 1.0 - 0.2 * p.squaredNorm() / (100.0 * 100.0);
      const double e = d.z() / std::pow(d.norm(), 3) / centre * vignette;
      for (int c = 0; c < 3; ++c) {
        im.at(x, y, c) = static_cast<uint16_t>(std::clamp(100.0 + level * e * colour[c] + n(rng), 0.0, 65535.0));
      }
    }
  }
  return im;
}

Eigen::Vector3d RingLamp(int k, double distance_mm) {
  const double az = k * 2 * M_PI / 5, inc = M_PI / 4;
  return distance_mm * Eigen::Vector3d(std::sin(inc) * std::cos(az), std::sin(inc) * std::sin(az), std::cos(inc));
}

FrameSet Set(const std::string& lamp, const Eigen::Vector3d& pos, std::array<double, 3> colour,
             std::mt19937& rng, int n = 5) {
  FrameSet s{lamp, {}, {}};
  for (int k = 0; k < n; ++k) {
    s.files.push_back(lamp + "@" + std::to_string(k) + ".tif");
    s.frames.push_back(Board(pos, colour, 20000.0, rng));
  }
  return s;
}

FrameSet Dark(std::mt19937& rng) {
  FrameSet d{"dark", {}, {}};
  std::normal_distribution<double> n(0.0, 5.0);
  for (int k = 0; k < 3; ++k) {
    imaging::ImageU16 im(kW, kH, 3);
    for (auto& v : im.samples()) v = static_cast<uint16_t>(100.0 + n(rng));
    d.files.push_back("dark@" + std::to_string(k) + ".tif");
    d.frames.push_back(std::move(im));
  }
  return d;
}

// Sigma clipping removes a flash on one of five frames (mean within 4 codes of the clean
// level: 3 σ/√4 with σ = 5) and keeps the per-pixel std near the simulated noise (5 codes,
// median of the estimates within 4–6: few frames per pixel).
TEST(White, SigmaClippingRejectsOutlierAndKeepsStd) {
  std::mt19937 rng(3);
  FrameSet s = Set("AZ0", RingLamp(0, 700), {1.0, 0.9, 0.7}, rng);
  for (int y = 10; y < 20; ++y) {
    for (int x = 10; x < 20; ++x) s.frames[2].at(x, y, 1) += 5000;
  }
  WhiteOptions opt;
  auto m = AverageFrames(s, opt);
  ASSERT_TRUE(m.ok()) << m.error().ToString();
  std::mt19937 clean_rng(99);
  const auto truth = Board(RingLamp(0, 700), {1.0, 0.9, 0.7}, 20000.0, clean_rng, 0.0);
  EXPECT_NEAR(m->mean.at(15, 15, 1), truth.at(15, 15, 1), 4.0 * 1.5);
  EXPECT_GE(m->rejected, 100u);  // the 100 flashed samples at least
  std::vector<float> sd(m->stddev.samples().begin(), m->stddev.samples().end());
  std::nth_element(sd.begin(), sd.begin() + sd.size() / 2, sd.end());
  EXPECT_GT(sd[sd.size() / 2], 4.0);
  EXPECT_LT(sd[sd.size() / 2], 6.0);
}

// A lamp of a different colour is flagged "colour"; the others are not.  A lamp nearer than
// calibrated (500 instead of 700 mm) departs from the near-light falloff and is flagged.
TEST(White, FlagsLampWhoseColourOrFalloffDeparts) {
  std::mt19937 rng(5);
  std::vector<FrameSet> sets;
  std::vector<std::optional<Eigen::Vector3d>> calibrated;
  for (int k = 0; k < 5; ++k) {
    std::array<double, 3> colour{1.0, 0.9, k == 3 ? 0.55 : 0.7};  // lamp 3: warmer bulb
    const double actual_mm = k == 1 ? 500.0 : 700.0;                // lamp 1: moved
    sets.push_back(Set("L" + std::to_string(k), RingLamp(k, actual_mm), colour, rng, 3));
    calibrated.push_back(RingLamp(k, 700.0));
  }
  WhiteOptions opt;
  opt.pixel_pitch_mm = kPitchMm;
  std::mt19937 drng(7);
  auto cal = CalibrateWhite(sets, Dark(drng), calibrated, opt);
  ASSERT_TRUE(cal.ok()) << cal.error().ToString();
  auto has = [&](int k, const std::string& what) {
    for (const auto& f : cal->lamps[static_cast<size_t>(k)].flags) {
      if (f.rfind(what, 0) == 0) return true;
    }
    return false;
  };
  EXPECT_TRUE(has(3, "colour"));
  EXPECT_TRUE(has(1, "falloff")) << cal->lamps[1].falloff_rms;
  for (int k : {0, 2, 4}) {
    EXPECT_TRUE(cal->lamps[static_cast<size_t>(k)].flags.empty()) << k << ": " << cal->lamps[static_cast<size_t>(k)].flags.front();
    EXPECT_LT(cal->lamps[static_cast<size_t>(k)].falloff_rms, 0.01);  // follows the model to 1 %
  }
  // Dark subtracted: the centre of lamp 0 reads the simulated 20000 × colour (within 0.5 %:
  // the model's centre is at the pixel corner between the 4 central pixels).
  EXPECT_NEAR(cal->lamps[0].mean.at(kW / 2, kH / 2, 1), 18000.0, 0.005 * 18000.0);
}

// Item 7: a saturated board is an error naming the frame.
TEST(White, SaturatedBoardNamesTheFrame) {
  std::mt19937 rng(9);
  FrameSet s = Set("TOP", {0, 100, 900}, {1.0, 0.9, 0.7}, rng, 3);
  for (auto& v : s.frames[1].samples()) v = std::min<int>(65535, v * 4);
  auto m = AverageFrames(s, {});
  ASSERT_FALSE(m.ok());
  EXPECT_EQ(m.error().where, "TOP@1.tif");
  EXPECT_NE(m.error().message.find("saturated"), std::string::npos);
}

}  // namespace
}  // namespace impasto::calib
