// Numerical stability of the photometric stages on hard cases (issue item 7), each its own
// test: degenerate light sets, shadows, clipping, grazing normals, impossible values and
// malformed stacks.  Every case must end in a finite archive or a clear error, never NaN.
#include <cmath>
#include <filesystem>

#include <gtest/gtest.h>

#include "estimator/estimator_test_util.h"
#include "estimator/photometric.h"
#include "imaging/stack_io.h"
#include "imaging/test_util.h"

namespace impasto::estimator {
namespace {

using testing_util::AllFinite;
using testing_util::AngleDeg;
using testing_util::CompareNormals;
using testing_util::RenderStack;
using testing_util::RunPass;
using testing_util::SynthOptions;

// Invalid pixels carry the defined values the archive promises: Q = 0, normal (0, 0, 1), σ = 0.
void ExpectInvalidPixelsDefined(const testing_util::PassRun& r) {
  for (int y = 0; y < r.archive.height(); ++y)
    for (int x = 0; x < r.archive.width(); ++x) {
      if (r.archive.confidence.at(x, y) > 0.0f) continue;
      EXPECT_EQ(r.archive.normal_x.at(x, y), 0.0f);
      EXPECT_EQ(r.archive.normal_y.at(x, y), 0.0f);
      for (const auto& c : r.archive.coefficients) EXPECT_EQ(c.at(x, y), 0.0f);
      EXPECT_TRUE(r.quality.flags.at(x, y) & kFlagInvalid);
    }
}

TEST(Stability, KeptLightsCoplanarAreInvalidNotNan) {
  // All lamps in the x-z plane: LᵀL has rank 2, the y component of n is undetermined.
  SynthOptions o;
  o.lights.clear();
  for (double t : {-50.0, -30.0, -10.0, 0.0, 15.0, 35.0, 55.0}) {
    const double r = t * M_PI / 180.0;
    o.lights.emplace_back(std::sin(r), 0.0, std::cos(r));
  }
  const auto stack = RenderStack(o);
  for (Selection sel : {Selection::kNone, Selection::kPaperRule, Selection::kRobust}) {
    EstimatorOptions opt;
    opt.selection = sel;
    auto run = RunPass(stack, opt);
    ASSERT_TRUE(run.ok());
    EXPECT_TRUE(AllFinite(run->archive));
    EXPECT_EQ(run->counts.invalid, run->counts.pixels);
    ExpectInvalidPixelsDefined(*run);
  }
}

TEST(Stability, KeptLightsNearlyCoplanarGetLowConfidence) {
  // y spread of 0.02: solvable but √cond ≈ 50-100, so every normal is noise-amplified; the
  // quality must say so (Q < 0.1 via the √cond term 3/√cond) and stay finite.
  SynthOptions o;
  o.lights.clear();
  int k = 0;
  for (double t : {-50.0, -30.0, -10.0, 0.0, 15.0, 35.0, 55.0}) {
    const double r = t * M_PI / 180.0;
    o.lights.emplace_back(std::sin(r), (k++ % 2 ? 0.02 : -0.02), std::cos(r));
  }
  o.read_noise_codes = 20.0;
  const auto stack = RenderStack(o);
  EstimatorOptions opt;
  auto run = RunPass(stack, opt);
  ASSERT_TRUE(run.ok());
  EXPECT_TRUE(AllFinite(run->archive));
  EXPECT_GT(run->quality.sqrt_cond.at(10, 10), 20.0f);
  EXPECT_LT(run->archive.confidence.at(10, 10), 0.1f);
}

TEST(Stability, FewerThanThreeKeptLightsIsInvalid) {
  // 7 of 9 lamps off (frames black): only 2 samples above the noise floor.
  SynthOptions o;
  auto stack = RenderStack(o);
  for (size_t j = 2; j < stack.frames.size(); ++j)
    for (auto& v : stack.frames[j].image.samples()) v = 0;
  for (Selection sel : {Selection::kPaperRule, Selection::kRobust}) {
    EstimatorOptions opt;
    opt.selection = sel;
    auto run = RunPass(stack, opt);
    ASSERT_TRUE(run.ok());
    EXPECT_EQ(run->counts.invalid, run->counts.pixels) << static_cast<int>(sel);
    EXPECT_LE(run->quality.kept_count.at(3, 3), 2);
    ExpectInvalidPixelsDefined(*run);
  }
}

TEST(Stability, EverySampleInShadowBlackPaint) {
  // Black paint (albedo 1e-4): every sample sits below the noise floor estimated from the
  // dark frame (5√2 σ of 3-code read noise): all pixels invalid, flagged shadow, finite.
  SynthOptions o;
  o.albedo = Eigen::Vector3d(1e-4, 1e-4, 1e-4);
  o.black_level = 200.0;
  o.read_noise_codes = 3.0;
  auto stack = RenderStack(o);
  imaging::ImageU16 dark(o.width, o.height, 3);
  std::mt19937 rng(7);
  std::normal_distribution<double> nd(0.0, 3.0);
  for (auto& v : dark.samples()) v = static_cast<uint16_t>(std::lround(200.0 + nd(rng)));
  stack.dark = dark;
  stack.black_level = 200.0;
  EstimatorOptions opt;
  auto run = RunPass(stack, opt);
  ASSERT_TRUE(run.ok());
  EXPECT_TRUE(AllFinite(run->archive));
  EXPECT_EQ(run->counts.invalid, run->counts.pixels);
  EXPECT_EQ(run->counts.shadowed, run->counts.pixels);
  ExpectInvalidPixelsDefined(*run);
}

TEST(Stability, SaturatedSamplesAreDroppedNotFitted) {
  // Over-exposed: the brightest lamps clip at 65535.  The robust rule drops the
  // clipped samples (flag bit 0) and keeps quantisation-level accuracy (< 0.1°); plain
  // least squares fitting the clipped values is visibly worse.
  SynthOptions o;
  imaging::ImageF truth;
  auto stack = RenderStack(o, &truth);
  // Frames exposed 3.5× longer than the board: a common scale leaves the normals unchanged
  // (eq. 4 normalises |b|) but the samples above 65535 / 3.5 clip.
  for (auto& f : stack.frames)
    for (auto& v : f.image.samples()) v = static_cast<uint16_t>(std::min(65535.0, v * 3.5));
  EstimatorOptions robust;
  EstimatorOptions none;
  none.selection = Selection::kNone;
  auto a = RunPass(stack, robust);
  auto b = RunPass(stack, none);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_GT(a->counts.saturated, 0);
  const auto ea = CompareNormals(a->archive, truth);
  EXPECT_LT(ea.mean_deg, 0.1);
  EXPECT_GT(CompareNormals(b->archive, truth).mean_deg, 3.0 * ea.mean_deg);
  EXPECT_TRUE(AllFinite(a->archive));
}

TEST(Stability, NormalTiltedTowardNinetyDegrees) {
  // n at 88° tilt: most lamps are behind the surface; cos θ → 0 in eq. (6) for the TOP lamp.
  // The result is either a correct normal (< 1°) with finite, bounded ρ′, or invalid.
  const double t = 88.0 * M_PI / 180.0;
  const Eigen::Vector3d n(std::sin(t), 0.0, std::cos(t));
  SynthOptions o;
  o.width = o.height = 8;
  o.normal = [n](int, int) { return n; };
  const auto stack = RenderStack(o);
  for (Selection sel : {Selection::kNone, Selection::kPaperRule, Selection::kRobust}) {
    EstimatorOptions opt;
    opt.selection = sel;
    auto run = RunPass(stack, opt);
    ASSERT_TRUE(run.ok());
    EXPECT_TRUE(AllFinite(run->archive));
    if (run->archive.confidence.at(4, 4) > 0.0f && sel == Selection::kRobust) {
      const double nx = run->archive.normal_x.at(4, 4), ny = run->archive.normal_y.at(4, 4);
      const Eigen::Vector3d e(nx, ny, std::sqrt(std::max(0.0, 1 - nx * nx - ny * ny)));
      EXPECT_LT(AngleDeg(e, n), 1.0);
      for (int c = 0; c < 3; ++c) EXPECT_NEAR(run->rho.at(4, 4, c), o.albedo(c), 0.02);
    }
    for (float v : run->rho.samples()) EXPECT_TRUE(std::isfinite(v));
  }
}

TEST(Stability, ImpossibleValuesGiveInvalidPixelsNotNan) {
  // uint16 frames cannot hold NaN/Inf; the impossible values they can hold are a white board
  // darker than the dark level (eq. 6 would divide by ≤ 0) and frames clipped everywhere.
  SynthOptions o;
  o.black_level = 100.0;
  auto stack = RenderStack(o);
  stack.black_level = 100.0;
  for (auto& w : stack.white)
    for (int x = 0; x < o.width; ++x)
      for (int c = 0; c < 3; ++c) w.at(x, 0, c) = 50;  // row 0: board below black
  for (auto& f : stack.frames)
    for (int x = 0; x < o.width; ++x)
      for (int c = 0; c < 3; ++c) f.image.at(x, 1, c) = 65535;  // row 1: all clipped
  EstimatorOptions opt;
  auto run = RunPass(stack, opt);
  ASSERT_TRUE(run.ok());
  EXPECT_TRUE(AllFinite(run->archive));
  for (int x = 0; x < o.width; ++x) {
    EXPECT_EQ(run->archive.confidence.at(x, 0), 0.0f);
    EXPECT_EQ(run->archive.confidence.at(x, 1), 0.0f);
    EXPECT_TRUE(run->quality.flags.at(x, 1) & kFlagSaturated);
  }
  EXPECT_GT(run->archive.confidence.at(5, 5), 0.0f);
}

TEST(Stability, EmptyStackIsAClearError) {
  imaging::Stack s;
  s.source = "empty.json";
  auto r = FlatFieldSetup::Create(s, EstimatorOptions{});
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().ToString().find("no frames"), std::string::npos);
  EXPECT_NE(r.error().ToString().find("empty.json"), std::string::npos);
}

TEST(Stability, MismatchedFrameSizeNamesTheFrame) {
  auto stack = RenderStack(SynthOptions{});
  stack.frames[3].image = imaging::ImageU16(31, 32, 3);
  stack.frames[3].file = "004.png";
  auto r = FlatFieldSetup::Create(stack, EstimatorOptions{});
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().ToString().find("frame 4 (004.png)"), std::string::npos) << r.error().ToString();
}

TEST(Stability, MismatchedWhiteCountIsAClearError) {
  auto stack = RenderStack(SynthOptions{});
  stack.white.pop_back();
  auto r = FlatFieldSetup::Create(stack, EstimatorOptions{});
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().ToString().find("8 white frames for 9 frames"), std::string::npos) << r.error().ToString();
}

TEST(Stability, TooFewLightsIsAClearError) {
  SynthOptions o;
  o.lights.resize(2);
  auto r = FlatFieldSetup::Create(RenderStack(o), EstimatorOptions{});
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("at least 3 lights"), std::string::npos);
}

TEST(Stability, MissingFrameFileIsAClearErrorThroughTheReader) {
  // The CLI path: a manifest naming a file that is not there fails in ReadStack, naming it.
  imaging::testing_util::TempDir dir("estimator_missing");
  auto stack = RenderStack(SynthOptions{});
  ASSERT_TRUE(imaging::WriteStack(stack, dir.path()).ok());
  int removed = 0;
  for (const auto& e : std::filesystem::recursive_directory_iterator(dir.path())) {
    if (e.path().extension() == ".png" && e.path().parent_path().filename() == "frames" && removed == 0) {
      std::filesystem::remove(e.path());
      ++removed;
      break;
    }
  }
  ASSERT_EQ(removed, 1);
  auto r = imaging::ReadStack(dir.path());
  ASSERT_FALSE(r.ok());
  EXPECT_FALSE(r.error().ToString().empty());
}

}  // namespace
}  // namespace impasto::estimator
