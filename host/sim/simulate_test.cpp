// The simulator against closed forms: eq. (1)/(10) on a flat patch, the inverse-square law
// on the white board, sensor noise statistics, clipping and determinism.
#include "sim/simulate.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <optional>

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include "sim/test_util.h"
#include "spectral/library.h"

namespace impasto::sim {
namespace {

using testing::FlatPainting;
using testing::OneLamp;
using testing::SmallScene;

constexpr double kDeg = std::numbers::pi / 180.0;

// Fresnel reflectance of unpolarised light from the textbook Fresnel equations (Born & Wolf
// §1.5.2) with Snell's law — an independent route to METHOD.md eq. (12).
double FresnelTextbook(double theta_i, double n) {
  const double theta_t = std::asin(std::sin(theta_i) / n);
  const double rs = std::sin(theta_i - theta_t) / std::sin(theta_i + theta_t);
  const double rp = std::tan(theta_i - theta_t) / std::tan(theta_i + theta_t);
  return 0.5 * (rs * rs + rp * rp);
}

Result<Simulation> FlatPatch(SceneConfig c, double reflectance, const Rig& rig) {
  c.rig_override = {rig};
  IMPASTO_ASSIGN_OR_RETURN(SimInputs in, LoadInputs(c));
  for (auto& p : in.paints) p = spectral::Spectrum::Constant(reflectance);
  return SimulateWith(c, std::move(in), FlatPainting(c.width, c.height));
}

TEST(Simulate, FlatPatchMatchesEquationOneByHand) {
  SceneConfig c = SmallScene(16);
  ApplyNoisePreset("none", &c.sensor).ok();
  const double theta_l = 30.0 * kDeg;
  auto sim = FlatPatch(c, 0.5, OneLamp(30.0));
  ASSERT_TRUE(sim.ok()) << sim.error().ToString();
  // By hand: h_i = Σ E·0.5·R_i, W_i = Σ E·R_i over the 61 samples (Δλ cancels in ratios).
  auto cam = spectral::LoadCamera(spectral::kDefaultCamera);
  auto e = spectral::LoadIlluminant("A");
  ASSERT_TRUE(cam.ok() && e.ok());
  double h[3], w[3], w_max = 0.0;
  for (int i = 0; i < 3; ++i) {
    h[i] = w[i] = 0.0;
    for (int l = 0; l < spectral::kNumSamples; ++l) {
      h[i] += (*e)[l] * 0.5 * cam->rgb[static_cast<size_t>(i)][l];
      w[i] += (*e)[l] * cam->rgb[static_cast<size_t>(i)][l];
    }
    w_max = std::max(w_max, w[i]);
  }
  // Flat normal, v = +z, l at 30°: φ = θ_q = 15°, G = min(1, 2, 2 cos 30°) = 1.
  const double phi = 15.0 * kDeg;
  const double d = std::exp(-std::log(2.0) * phi * phi / (c.gamma_rad * c.gamma_rad));
  const double spec = c.beta * d * FresnelTextbook(phi, c.refractive_index) * 1.0 / 1.0;
  // Exposure: the board (0.99) under the only lamp, cos 30°, reaches 65 % of full well.
  const double k = 0.65 * c.sensor.full_well_e / (0.99 * std::cos(theta_l));
  const double gain = c.sensor.full_well_e / (16383.0 - 512.0);
  for (int i = 0; i < 3; ++i) {
    const double electrons = k * (std::cos(theta_l) * h[i] + spec * w[i]) / w_max;
    const double dn = 512.0 + electrons / gain;
    // Clean frames are float32: 1e-6 relative covers their rounding.
    EXPECT_NEAR(sim->clean[0].at(5, 7, i), dn, 1e-6 * dn) << "channel " << i;
    // Without noise the captured value is the clean value rounded to the nearest code.
    EXPECT_EQ(sim->stack.frames[0].image.at(5, 7, i), static_cast<uint16_t>(std::nearbyint(dn)));
  }
}

TEST(Simulate, WhiteBoardFollowsInverseSquareAndCosineForANearLamp) {
  SceneConfig c = SmallScene(101);
  c.pixel_pitch_mm = 1.0;  // a 101 mm board under a lamp 200 mm above its centre
  ApplyNoisePreset("none", &c.sensor).ok();
  auto sim = FlatPatch(c, 0.5, OneLamp(0.0, 200.0));
  ASSERT_TRUE(sim.ok()) << sim.error().ToString();
  const imaging::ImageF& board = sim->clean_white[0];
  const double black = sim->stack.black_level;
  const double centre = board.at(50, 50, 1) - black;
  // E ∝ cos θ / r² = d / r³ for a point source at height d: ratio (d / r)³.
  for (auto [x, y] : {std::pair{0, 0}, {100, 50}, {50, 0}, {20, 80}}) {
    const double dx = x - 50.0, dy = y - 50.0;
    const double r = std::sqrt(200.0 * 200.0 + dx * dx + dy * dy);
    const double expected = std::pow(200.0 / r, 3.0);
    // float32 storage: 1e-5 relative.
    EXPECT_NEAR((board.at(x, y, 1) - black) / centre, expected, 1e-5) << x << "," << y;
  }
  // The corner is visibly darker (≈ 0.82): the falloff is really there.
  EXPECT_LT((board.at(0, 0, 1) - black) / centre, 0.85);
}

TEST(Simulate, SameSeedGivesIdenticalBytesAndOtherSeedsDiffer) {
  SceneConfig c = SmallScene(64);
  auto a = Simulate(c);
  auto b = Simulate(c);
  c.seed = 2;
  auto other = Simulate(c);
  ASSERT_TRUE(a.ok() && b.ok() && other.ok());
  ASSERT_EQ(a->stack.frames.size(), 9u);
  for (size_t j = 0; j < a->stack.frames.size(); ++j) {
    const auto sa = a->stack.frames[j].image.samples();
    const auto sb = b->stack.frames[j].image.samples();
    EXPECT_TRUE(std::equal(sa.begin(), sa.end(), sb.begin())) << "frame " << j;
    const auto wa = a->stack.white[j].samples();
    const auto wb = b->stack.white[j].samples();
    EXPECT_TRUE(std::equal(wa.begin(), wa.end(), wb.begin())) << "white " << j;
    const auto so = other->stack.frames[j].image.samples();
    EXPECT_FALSE(std::equal(sa.begin(), sa.end(), so.begin())) << "frame " << j;
  }
  EXPECT_TRUE(std::equal(a->stack.dark->samples().begin(), a->stack.dark->samples().end(),
                         b->stack.dark->samples().begin()));
}

TEST(Simulate, ThreadCountDoesNotChangeTheBytes) {
  SceneConfig c = SmallScene(96);
  auto parallel = Simulate(c);
  std::optional<Result<Simulation>> serial;
  {
    tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
    serial.emplace(Simulate(c));
  }
  ASSERT_TRUE(parallel.ok() && serial->ok());
  for (size_t j = 0; j < parallel->stack.frames.size(); ++j) {
    const auto a = parallel->stack.frames[j].image.samples();
    const auto b = (*serial)->stack.frames[j].image.samples();
    EXPECT_TRUE(std::equal(a.begin(), a.end(), b.begin())) << "frame " << j;
  }
}

TEST(Simulate, FlatPatchNoiseHasPoissonPlusReadVariance) {
  SceneConfig c = SmallScene(128);
  c.beta = 0.0;
  auto sim = FlatPatch(c, 0.3, OneLamp(0.0));
  ASSERT_TRUE(sim.ok()) << sim.error().ToString();
  const SensorModel sensor(c.sensor);
  const double g = sensor.gain_e_per_dn();
  const int n = 128 * 128;
  auto check = [&](const imaging::ImageU16& img, const imaging::ImageF& clean, int ch) {
    double sum = 0.0, sum2 = 0.0;
    for (int y = 0; y < 128; ++y) {
      for (int x = 0; x < 128; ++x) {
        const double v = img.at(x, y, ch);
        sum += v;
        sum2 += v * v;
      }
    }
    const double mean = sum / n;
    const double var = sum2 / n - mean * mean;
    const double electrons = (clean.at(0, 0, ch) - sensor.black_dn()) * g;
    // Poisson electrons plus Gaussian read noise, in DN², plus 1/12 DN² of rounding.
    const double expected_var = (electrons + c.sensor.read_noise_e * c.sensor.read_noise_e) /
                                    (g * g) + 1.0 / 12.0;
    // 5 standard errors: √(var/n) for the mean, var·√(2/n) (≈ 1.1 %) for the variance.
    EXPECT_NEAR(mean, clean.at(0, 0, ch), 5.0 * std::sqrt(expected_var / n)) << "ch " << ch;
    EXPECT_NEAR(var, expected_var, 5.0 * expected_var * std::sqrt(2.0 / n)) << "ch " << ch;
  };
  for (int ch = 0; ch < 3; ++ch) {
    check(sim->stack.frames[0].image, sim->clean[0], ch);
    check(sim->stack.white[0], sim->clean_white[0], ch);
    check(*sim->stack.dark, *sim->clean_dark, ch);  // read noise alone around the black level
  }
}

TEST(Simulate, HighlightsClipAtTheWhiteLevelAndNothingExceedsIt) {
  SceneConfig c = SmallScene(64);
  c.beta = 2000.0;  // β·F(0) ≈ 67 × white: the TOP lamp's mirror lobe must saturate
  auto sim = Simulate(c);
  ASSERT_TRUE(sim.ok()) << sim.error().ToString();
  const auto white_level = static_cast<uint16_t>(sim->stack.white_level);
  EXPECT_EQ(white_level, 16383);
  size_t clipped = 0;
  for (const auto& f : sim->stack.frames) {
    for (uint16_t v : f.image.samples()) {
      ASSERT_LE(v, white_level);
      clipped += v == white_level;
    }
  }
  EXPECT_GT(clipped, 100u);
  // Without the lobe the brightest diffuse pixel stays below full scale (exposure 65 %).
  c.beta = 0.0;
  auto matte = Simulate(c);
  ASSERT_TRUE(matte.ok());
  uint16_t brightest = 0;
  for (const auto& f : matte->stack.frames) {
    brightest = std::max(brightest, *std::max_element(f.image.samples().begin(),
                                                      f.image.samples().end()));
  }
  EXPECT_LT(brightest, white_level);
  EXPECT_GT(brightest, 0.3 * white_level);
}

TEST(Simulate, TwelveAndSixteenBitSensorsUseTheirOwnCodeRange) {
  for (int bits : {12, 16}) {
    SceneConfig c = SmallScene(32);
    c.sensor.bits = bits;
    c.beta = 2000.0;
    auto sim = Simulate(c);
    ASSERT_TRUE(sim.ok());
    const double white = std::ldexp(1.0, bits) - 1.0;
    EXPECT_EQ(sim->stack.white_level, white);
    EXPECT_EQ(sim->stack.black_level, std::ldexp(1.0, bits - 5));
    uint16_t m = 0;
    for (const auto& f : sim->stack.frames) {
      m = std::max(m, *std::max_element(f.image.samples().begin(), f.image.samples().end()));
    }
    EXPECT_EQ(m, static_cast<uint16_t>(white)) << bits << " bits";
  }
}

}  // namespace
}  // namespace impasto::sim
