#include "calib/bundle.h"

#include <gtest/gtest.h>

#include <fstream>
#include <random>

#include <unistd.h>

#include "calib/lights.h"
#include "calib/linearity.h"
#include "calib/white.h"

namespace impasto::calib {
namespace {

namespace fs = std::filesystem;

class BundleTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("impasto_bundle_test_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    // A light file for 3 lamps, one distant (no position).
    cal_.camera = {8, 6, 2.0, 1500.0, -1, -1};
    cal_.sphere_diameter_mm = 25.4;
    for (int k = 0; k < 3; ++k) {
      LampCalibration l;
      l.name = "L" + std::to_string(k);
      const Eigen::Vector3d p(300.0 * std::cos(k * 2.0), 300.0 * std::sin(k * 2.0), 400.0);
      l.direction = p.normalized();
      if (k < 2) l.position_mm = p;
      cal_.lamps.push_back(l);
    }
    ASSERT_TRUE(WriteLightsJson(cal_, dir_ / "lights.json").ok());
    // White calibration: boards at levels 1000, 2000, 3000 and a dark frame of 50.
    WhiteCalibration white;
    for (int k = 0; k < 3; ++k) {
      LampWhite w;
      w.lamp = cal_.lamps[static_cast<size_t>(k)].name;
      w.mean = imaging::ImageF(8, 6, 3, 1000.0f * (k + 1));
      w.stddev = imaging::ImageF(8, 6, 3, 2.0f);
      w.mean_rgb = {1000.0 * (k + 1), 1000.0 * (k + 1), 1000.0 * (k + 1)};
      white.lamps.push_back(std::move(w));
    }
    white.dark = imaging::ImageF(8, 6, 3, 50.0f);
    white.dark_stddev = imaging::ImageF(8, 6, 3, 1.0f);
    ASSERT_TRUE(WriteWhiteCalibration(white, dir_ / "white").ok());
    LinearityResult lin;
    lin.white_level = 59000.0, lin.black_level = 50.0;
    ASSERT_TRUE(WriteLinearityJson(lin, dir_ / "linearity.json").ok());
    in_.lights_json = dir_ / "lights.json";
    in_.white_dir = dir_ / "white";
    in_.linearity_json = dir_ / "linearity.json";
    in_.illuminant = "A";
    in_.lux = {{"L0", 1200.0}};
    in_.lux_per_code = 0.5;
    in_.white_reflectance = 0.99;
  }
  void TearDown() override { fs::remove_all(dir_); }

  fs::path dir_;
  LightCalibration cal_;
  BundleInputs in_;
};

// Everything written comes back: directions (exact: JSON keeps 17 digits), positions, levels,
// white and dark frames, illuminant (CIE A resampled, 1e-9), and the illuminance either
// entered or derived from the board (closed form: 0.5 lux/code × 2000 / 0.99).
TEST_F(BundleTest, RoundTrip) {
  auto w = WriteBundle(in_, dir_ / "bundles");
  ASSERT_TRUE(w.ok()) << w.error().ToString();
  auto b = LoadBundle(dir_ / "bundles");  // the root: follows `current`
  ASSERT_TRUE(b.ok()) << b.error().ToString();
  EXPECT_EQ(b->version_id, w->version_id);
  ASSERT_EQ(b->lamps.size(), 3u);
  for (size_t k = 0; k < 3; ++k) {
    EXPECT_EQ(b->lamps[k].name, cal_.lamps[k].name);
    EXPECT_LT((b->lamps[k].direction - cal_.lamps[k].direction).norm(), 1e-15);
    EXPECT_EQ(b->lamps[k].position_mm.has_value(), cal_.lamps[k].position_mm.has_value());
  }
  EXPECT_DOUBLE_EQ(*b->lamps[0].illuminance_lux, 1200.0);
  EXPECT_NEAR(*b->lamps[1].illuminance_lux, 0.5 * 2000.0 / 0.99, 1e-9);
  EXPECT_DOUBLE_EQ(*b->white_level, 59000.0);
  ASSERT_EQ(b->white.size(), 3u);
  EXPECT_FLOAT_EQ(b->white[2].at(3, 3, 1), 3000.0f);
  ASSERT_TRUE(b->dark.has_value());
  auto a = spectral::LoadIlluminant("A");
  ASSERT_TRUE(a.ok() && b->illuminant.has_value());
  for (int i = 0; i < spectral::kNumSamples; ++i) EXPECT_NEAR((*b->illuminant)[i], (*a)[i], 1e-9 * (*a)[i]);
}

// Versioning: the same content keeps its version; a changed calibration gets a new one,
// `current` moves to it and the old version stays for archives that name it.
TEST_F(BundleTest, ChangedCalibrationGetsNewVersion) {
  auto v1 = WriteBundle(in_, dir_ / "bundles");
  ASSERT_TRUE(v1.ok()) << v1.error().ToString();
  auto again = WriteBundle(in_, dir_ / "bundles");
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(again->version_id, v1->version_id);
  EXPECT_TRUE(again->unchanged);
  cal_.lamps[1].position_mm->x() += 1.0;  // one lamp moved by 1 mm
  ASSERT_TRUE(WriteLightsJson(cal_, dir_ / "lights.json").ok());
  auto v2 = WriteBundle(in_, dir_ / "bundles");
  ASSERT_TRUE(v2.ok());
  EXPECT_NE(v2->version_id, v1->version_id);
  EXPECT_EQ(LoadBundle(dir_ / "bundles")->version_id, v2->version_id);
  EXPECT_EQ(LoadBundle(dir_ / "bundles" / v1->version_id)->version_id, v1->version_id);
}

// A file changed after the bundle was made is refused, naming the file.
TEST_F(BundleTest, TamperedFileIsRefused) {
  auto w = WriteBundle(in_, dir_ / "bundles");
  ASSERT_TRUE(w.ok());
  std::ofstream(w->dir / "linearity.json", std::ios::app) << " ";
  auto b = LoadBundle(w->dir);
  ASSERT_FALSE(b.ok());
  EXPECT_NE(b.error().where.find("linearity.json"), std::string::npos) << b.error().ToString();
}

// ApplyBundle fills the stack (directions, positions, white, dark, levels); a frame whose lamp
// the bundle lacks is an error naming the frame.
TEST_F(BundleTest, ApplyToStack) {
  auto w = WriteBundle(in_, dir_ / "bundles");
  ASSERT_TRUE(w.ok());
  auto b = LoadBundle(w->dir);
  ASSERT_TRUE(b.ok());
  imaging::Stack s;
  for (const char* name : {"L2", "L0", "L1"}) {
    imaging::Frame f;
    f.file = std::string(name) + ".png";
    f.lamp.name = name;
    f.image = imaging::ImageU16(8, 6, 3, 100);
    s.frames.push_back(std::move(f));
  }
  ASSERT_TRUE(ApplyBundle(*b, &s).ok());
  EXPECT_LT((s.frames[0].lamp.direction - cal_.lamps[2].direction).norm(), 1e-12);
  EXPECT_FALSE(s.frames[0].lamp.position_mm.has_value());
  EXPECT_TRUE(s.frames[1].lamp.position_mm.has_value());
  ASSERT_EQ(s.white.size(), 3u);
  // L2's board: stored dark-subtracted (3000), handed to the stack raw like its frames (+50),
  // because the estimator subtracts the stack's dark from the white frames itself.
  EXPECT_EQ(s.white[0].at(0, 0, 0), 3050);
  EXPECT_DOUBLE_EQ(s.white_level, 59000.0);
  EXPECT_EQ(s.dark->at(0, 0, 0), 50);
  s.frames[2].lamp.name = "L9";
  auto bad = ApplyBundle(*b, &s);
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.error().where, "L1.png");
}

}  // namespace
}  // namespace impasto::calib
