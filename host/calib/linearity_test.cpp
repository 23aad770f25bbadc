#include "calib/linearity.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace impasto::calib {
namespace {

// A sensor that is linear up to a knee, then compresses smoothly toward full well and clips:
// f(x) = x for x ≤ k, k + (S − k) tanh((x − k)/(S − k)) above (continuous slope at k).
constexpr double kKnee = 50000.0, kFull = 60000.0, kBlack = 256.0;
double Sensor(double x) {
  return x <= kKnee ? x : kKnee + (kFull - kKnee) * std::tanh((x - kKnee) / (kFull - kKnee));
}
// The closed-form truth: the measured level where (x − f(x))/x = 1 %, found by bisection.
double TrueThreshold() {
  double lo = kKnee, hi = 2 * kFull;
  for (int i = 0; i < 200; ++i) {
    const double mid = 0.5 * (lo + hi);
    ((mid - Sensor(mid)) / mid < 0.01 ? lo : hi) = mid;
  }
  return Sensor(lo) + kBlack;
}

// A white board with falloff (gain 0.6 .. 1.0 across it), exposures in 1.25× steps, noise of
// 20 codes, quantised to 16 bits.
std::vector<ExposureFrame> Series(int n, unsigned seed = 1) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, 20.0);
  std::vector<ExposureFrame> out;
  for (int k = 0; k < n; ++k) {
    const double t_ms = std::pow(1.25, k);
    imaging::ImageU16 im(120, 80, 1);
    for (int y = 0; y < 80; ++y) {
      for (int x = 0; x < 120; ++x) {
        const double g = 3000.0 * (0.6 + 0.4 * std::exp(-((x - 60.0) * (x - 60.0) + (y - 40.0) * (y - 40.0)) / 3000.0));
        const double v = kBlack + Sensor(g * t_ms) + noise(rng);
        im.at(x, y) = static_cast<uint16_t>(std::clamp(std::round(v), 0.0, 65535.0));
      }
    }
    out.push_back({"white_" + std::to_string(k) + ".tif", t_ms, std::move(im)});
  }
  return out;
}

ExposureFrame Dark() {
  imaging::ImageU16 im(120, 80, 1, static_cast<uint16_t>(kBlack));
  return {"dark.tif", 0.0, std::move(im)};
}

// Issue item 6: the linearity threshold within 1 % of the closed-form truth.
TEST(Linearity, ThresholdWithinOnePercentOfClosedForm) {
  auto res = MeasureLinearity(Series(16), Dark(), {});
  ASSERT_TRUE(res.ok()) << res.error().ToString();
  const double truth = TrueThreshold();
  std::printf("threshold %.1f, truth %.1f (%.3f %%)\n", res->white_level, truth,
              100 * (res->white_level - truth) / truth);
  EXPECT_NEAR(res->white_level, truth, 0.01 * truth);  // 1 %
  EXPECT_NEAR(res->black_level, kBlack, 1.0);           // the dark frame's level
  EXPECT_TRUE(res->channels[0].reached);
  EXPECT_LT(res->channels[0].rms_departure, 0.005);     // linear below the threshold
}

// Without a dark frame the black level comes from the fit's intercept (within 40 codes:
// 2 σ of the noise over few frames) and the threshold still lands within 1 %.
TEST(Linearity, BlackFromInterceptWithoutDarkFrame) {
  auto res = MeasureLinearity(Series(16), std::nullopt, {});
  ASSERT_TRUE(res.ok()) << res.error().ToString();
  EXPECT_NEAR(res->black_level, kBlack, 40.0);
  EXPECT_NEAR(res->white_level, TrueThreshold(), 0.01 * TrueThreshold());
}

// Item 7: a series that is not monotonic is an error naming the offending frame.
TEST(Linearity, NonMonotonicSeriesNamesTheFrame) {
  auto frames = Series(10);
  std::swap(frames[6].image, frames[7].image);  // frame 7 now darker than frame 6
  auto res = MeasureLinearity(frames, Dark(), {});
  ASSERT_FALSE(res.ok());
  EXPECT_NE(res.error().where.find("white_7.tif"), std::string::npos) << res.error().ToString();
  EXPECT_NE(res.error().message.find("not monotonic"), std::string::npos);
}

// Two frames claiming one exposure are refused, naming the second.
TEST(Linearity, DuplicateExposureIsRefused) {
  auto frames = Series(6);
  frames[3].exposure_ms = frames[2].exposure_ms;
  auto res = MeasureLinearity(frames, Dark(), {});
  ASSERT_FALSE(res.ok());
  EXPECT_NE(res.error().where.find("white_3.tif"), std::string::npos) << res.error().ToString();
}

}  // namespace
}  // namespace impasto::calib
