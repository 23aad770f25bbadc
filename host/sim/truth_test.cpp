// Writing a simulation and reading it back: the stack through imaging's manifest reader, the
// truth through ReadTruth; the basis option; scene-file errors.
#include "sim/truth.h"

#include <filesystem>
#include <fstream>
#include <numbers>

#include <gtest/gtest.h>

#include "imaging/image_io.h"
#include "imaging/stack_io.h"
#include "sim/output.h"
#include "sim/simulate.h"
#include "sim/test_util.h"

namespace impasto::sim {
namespace {

namespace fs = std::filesystem;
using testing::SmallScene;
using testing::TempDir;

TEST(Truth, RoundTripThroughDiskKeepsNormalsSpectraLampsAndFrames) {
  SceneConfig c = SmallScene(48);
  auto sim = Simulate(c);
  ASSERT_TRUE(sim.ok()) << sim.error().ToString();
  const fs::path out = TempDir("stack");
  ASSERT_TRUE(WriteSimulation(*sim, out).ok());
  // No temporary directory is left beside the output.
  for (const auto& e : fs::directory_iterator(out.parent_path())) {
    EXPECT_EQ(e.path().filename().string().find(".impasto_sim_RoundTrip"), std::string::npos);
  }
  auto truth = ReadTruth(out);
  ASSERT_TRUE(truth.ok()) << truth.error().ToString();
  EXPECT_EQ(truth->width, 48);
  EXPECT_EQ(truth->gamma_rad, c.gamma_rad);
  EXPECT_EQ(truth->beta, c.beta);
  EXPECT_EQ(truth->refractive_index, c.refractive_index);
  ASSERT_EQ(truth->lamps.size(), 9u);
  for (size_t j = 0; j < 9; ++j) {
    EXPECT_LT((truth->lamps[j].direction - sim->inputs.lamps.lamps[j].direction).norm(), 1e-12);
    ASSERT_TRUE(truth->lamps[j].position_mm.has_value());
  }
  // EXR float32 normals are bit-exact; palette CSV keeps shortest round-trip decimals.
  for (int y = 0; y < 48; y += 5) {
    for (int x = 0; x < 48; x += 3) {
      for (int k = 0; k < 3; ++k) {
        EXPECT_EQ(truth->normals.at(x, y, k), sim->painting->normals.at(x, y, k));
      }
      const auto& s = truth->SpectrumAt(x, y);
      const auto& expected = sim->inputs.paints[sim->painting->region.at(x, y)];
      for (int l = 0; l < spectral::kNumSamples; ++l) EXPECT_NEAR(s[l], expected[l], 1e-12);
    }
  }
  // The stack reads back through the manifest reader with the same pixels and metadata.
  auto stack = imaging::ReadManifestStack(out);
  ASSERT_TRUE(stack.ok()) << stack.error().ToString();
  ASSERT_EQ(stack->frames.size(), 9u);
  EXPECT_EQ(stack->white.size(), 9u);
  EXPECT_TRUE(stack->dark.has_value());
  EXPECT_EQ(stack->bit_depth, 14);
  EXPECT_EQ(stack->black_level, 512.0);
  EXPECT_NEAR(stack->pixel_pitch_mm, 0.2, 1e-12);
  for (size_t j = 0; j < 9; ++j) {
    const auto a = stack->frames[j].image.samples();
    const auto b = sim->stack.frames[j].image.samples();
    EXPECT_TRUE(std::equal(a.begin(), a.end(), b.begin())) << "frame " << j;
  }
  ASSERT_EQ(truth->clean_frames.size(), 9u);
  auto clean = imaging::ReadImageF(truth->clean_frames[3]);
  ASSERT_TRUE(clean.ok());
  EXPECT_EQ(clean->at(10, 11, 1), sim->clean[3].at(10, 11, 1));
  // A second write to the same place is refused without overwrite, accepted with it.
  EXPECT_FALSE(WriteSimulation(*sim, out).ok());
  EXPECT_TRUE(WriteSimulation(*sim, out, {.overwrite = true}).ok());
  fs::remove_all(out);
}

TEST(Truth, BasisProjectionMakesSpectraExactlyThreeCoefficients) {
  const fs::path dir = TempDir("basis");
  fs::create_directories(dir);
  // A smooth 3-function basis: constant, linear and quadratic in wavelength.
  {
    std::ofstream f(dir / "basis.csv");
    f << "wavelength_nm,b0,b1,b2\n";
    for (int l = 380; l <= 730; l += 10) {
      const double t = (l - 550.0) / 150.0;
      f << l << ",1," << t << "," << t * t << "\n";
    }
  }
  SceneConfig c = SmallScene(32);
  c.basis = (dir / "basis.csv").string();
  auto sim = Simulate(c);
  ASSERT_TRUE(sim.ok()) << sim.error().ToString();
  ASSERT_TRUE(sim->inputs.basis.has_value());
  const auto& b = *sim->inputs.basis;
  for (size_t r = 0; r < sim->inputs.paints.size(); ++r) {
    const Eigen::Vector3d& s = sim->inputs.coefficients[r];
    for (int l = 0; l < spectral::kNumSamples; ++l) {
      EXPECT_NEAR(sim->inputs.paints[r][l], s[0] * b[0][l] + s[1] * b[1][l] + s[2] * b[2][l], 1e-12);
    }
    // Projecting the projected spectrum again changes nothing (least-squares idempotence).
    auto again = ProjectOntoBasis(sim->inputs.paints[r], b);
    ASSERT_TRUE(again.ok());
    EXPECT_LT((*again - s).norm(), 1e-9);
  }
  const fs::path out = dir / "stack";
  ASSERT_TRUE(WriteSimulation(*sim, out).ok());
  auto truth = ReadTruth(out);
  ASSERT_TRUE(truth.ok()) << truth.error().ToString();
  ASSERT_TRUE(truth->coefficients.has_value());
  const int region = sim->painting->region.at(7, 9);
  EXPECT_FLOAT_EQ(truth->coefficients->at(7, 9, 1),
                  static_cast<float>(sim->inputs.coefficients[static_cast<size_t>(region)][1]));
  fs::remove_all(dir);
}

TEST(SceneFile, UnknownKeysAndBadValuesNameTheField) {
  SceneConfig c;
  Status s = ApplySceneJson(R"({"widht": 64})", "scene.json", &c);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.error().ToString().find("widht"), std::string::npos);
  EXPECT_NE(s.error().ToString().find("scene.json"), std::string::npos);
  s = ApplySceneJson(R"({"sensor": {"bits": 13}})", "scene.json", &c);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.error().message.find("sensor.bits"), std::string::npos);
  s = ApplySceneJson(R"({"rig": {"lamps": [{"incidence_deg": 95}]}})", "s.json", &c);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.error().message.find("lamps[0].incidence_deg"), std::string::npos);
  EXPECT_FALSE(ApplySceneJson("{not json", "s.json", &c).ok());
}

TEST(SceneFile, OverridesDefaultsAndInlineRigResolvesToLamps) {
  SceneConfig c;
  ASSERT_TRUE(ApplySceneJson(R"({"width": 80, "height": 60, "beta": 12.5, "noise": "none",
      "format": "png", "rig": {"distance_mm": 500, "lamps": [
        {"name": "A", "azimuth_deg": 90, "incidence_deg": 60},
        {"name": "B", "position_mm": [0, 0, 300], "intensity": 2}]}})", "s.json", &c).ok());
  EXPECT_EQ(c.width, 80);
  EXPECT_EQ(c.beta, 12.5);
  EXPECT_FALSE(c.sensor.shot_noise);
  auto lamps = ResolveLamps(c);
  ASSERT_TRUE(lamps.ok()) << lamps.error().ToString();
  ASSERT_EQ(lamps->lamps.size(), 2u);
  // Azimuth 90° toward +y, 60° from the normal, 500 mm out.
  EXPECT_NEAR(lamps->lamps[0].position_mm->y(), 500.0 * std::sin(60.0 * std::numbers::pi / 180), 1e-9);
  EXPECT_NEAR(lamps->lamps[0].position_mm->x(), 0.0, 1e-9);
  EXPECT_NEAR(lamps->lamps[0].direction.z(), 0.5, 1e-12);
  EXPECT_EQ(lamps->intensities[1], 2.0);
  c.lamps_at_infinity = true;
  lamps = ResolveLamps(c);
  ASSERT_TRUE(lamps.ok());
  EXPECT_FALSE(lamps->lamps[0].position_mm.has_value());
  EXPECT_NEAR(lamps->lamps[0].direction.z(), 0.5, 1e-12);
}

TEST(SceneFile, DefaultRigIsTopPlusEightAzimuthsAtFortyFiveDegrees) {
  auto rig = LoadRig("booth9");
  ASSERT_TRUE(rig.ok()) << rig.error().ToString();
  ASSERT_EQ(rig->lamps.size(), 9u);
  EXPECT_EQ(rig->lamps[0].incidence_deg, 0.0);
  for (size_t j = 1; j < 9; ++j) {
    EXPECT_EQ(rig->lamps[j].incidence_deg, 45.0);
    EXPECT_EQ(rig->lamps[j].azimuth_deg, 45.0 * (j - 1));
    EXPECT_EQ(*rig->lamps[j].distance_mm, 1000.0);
  }
  EXPECT_FALSE(LoadRig("no-such-rig").ok());
}

}  // namespace
}  // namespace impasto::sim
