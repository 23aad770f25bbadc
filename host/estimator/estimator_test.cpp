// Estimate() end to end: the archive's contract (finite, invalid pixels defined, metadata,
// report), and the DiLiGenT 9-light regression that pins the robust rule's advantage.
#include <cmath>

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "common/paths.h"
#include "estimator/estimator.h"
#include "estimator/estimator_test_util.h"
#include "estimator/evaluate.h"
#include "estimator/selection.h"
#include "imaging/mat_v5.h"
#include "imaging/stack_io.h"

namespace impasto::estimator {
namespace {

using testing_util::AllFinite;
using testing_util::RenderStack;
using testing_util::SynthOptions;

TEST(Estimate, ArchiveIsCompleteFiniteAndReportsWhatWasModelled) {
  SynthOptions o;
  o.beta = 0.5;
  o.read_noise_codes = 10.0;
  imaging::ImageF truth;
  const auto stack = RenderStack(o, &truth);
  auto r = Estimate(stack, EstimatorOptions{});
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  EXPECT_TRUE(AllFinite(r->archive));
  EXPECT_EQ(r->archive.width(), o.width);
  EXPECT_FALSE(r->archive.basis_source.empty());
  EXPECT_FALSE(r->archive.camera.empty());
  // 32 × 32 px cannot hold 50 reliable highlight samples: the lobe is declined with a reason.
  if (!r->archive.specular.present) {
    EXPECT_FALSE(r->archive.specular.reason.empty());
  }
  const auto j = nlohmann::json::parse(r->report_json);
  EXPECT_TRUE(j["modelled"].contains("ambient"));
  EXPECT_TRUE(j["modelled"].contains("specular"));
  EXPECT_EQ(j["selection"]["method"], "robust");
  // Noise of 10 codes at 40000 full scale: normals within 0.5° on average.
  auto e = CompareNormals(r->archive, truth);
  ASSERT_TRUE(e.ok());
  EXPECT_LT(e->mean_deg, 0.5);
  EXPECT_EQ(e->flagged_fraction, 0.0);
}

TEST(Estimate, BadOptionsAreClearErrors) {
  const auto stack = RenderStack(SynthOptions{});
  EstimatorOptions o;
  o.min_kept = 2;
  auto r = Estimate(stack, o);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().where, "options.min_kept");
}

TEST(Estimate, ConfidenceOrdersWellAndIllPosedPixels) {
  // Q is 1 for a clean 9-lamp fit and drops with fewer kept lights and a worse condition.
  EXPECT_FLOAT_EQ(Confidence(9, 1.6f, 0.0f), 1.0f);
  EXPECT_LT(Confidence(3, 1.6f, 0.0f), Confidence(5, 1.6f, 0.0f));
  EXPECT_LT(Confidence(9, 30.0f, 0.0f), 0.11f);
  EXPECT_NEAR(Confidence(9, 1.0f, 0.1f), 0.5f, 1e-6f);
  EXPECT_GT(Confidence(3, 1e6f, 10.0f), 0.0f);  // valid pixels never reach Q = 0
}

// DiLiGenT 9-light subset (../shared/data/README.md): the robust default must beat plain
// least squares and the paper's rule on both mean and median angular error.  Measured
// (docs/estimator.md): ball robust 1.94° / 1.87°, paper 2.69° / 1.90°, LS 4.14° / 2.58°;
// cat robust 6.24° / 4.20°, paper 7.96° / 4.69°, LS 8.89° / 6.48°.  Asserted with margins of
// 0.3° (mean) and 0.02° (median; the ball's median margin is only 0.03°: stated as such).
TEST(Estimate, DiligentNineLightsRobustBeatsLeastSquaresAndPaperRule) {
  const auto shared = SharedDataDir();
  if (!shared || !std::filesystem::exists(*shared / "diligent")) {
    GTEST_SKIP() << "DiLiGenT data not found (../shared/data/diligent)";
  }
  for (const char* object : {"ballPNG", "catPNG"}) {
    const auto dir = *shared / "diligent" / object;
    imaging::StackReadOptions ro;
    ro.lights = {52, 92, 80, 56, 32, 44, 25, 49, 73};
    auto stack = imaging::ReadStack(dir, ro);
    ASSERT_TRUE(stack.ok()) << stack.error().ToString();
    auto truth = imaging::ReadDiligentNormals(dir / "Normal_gt.mat");
    ASSERT_TRUE(truth.ok()) << truth.error().ToString();
    NormalErrors e[3];
    const Selection sels[3] = {Selection::kNone, Selection::kPaperRule, Selection::kRobust};
    for (int i = 0; i < 3; ++i) {
      EstimatorOptions o;
      o.selection = sels[i];
      o.fit_specular = false;
      auto r = Estimate(*stack, o);
      ASSERT_TRUE(r.ok()) << r.error().ToString();
      auto err = CompareNormals(r->archive, *truth, stack->mask ? &*stack->mask : nullptr);
      ASSERT_TRUE(err.ok());
      e[i] = *err;
    }
    for (int i = 0; i < 2; ++i) {
      EXPECT_LT(e[2].mean_deg + 0.3, e[i].mean_deg) << object << " vs " << i;
      EXPECT_LT(e[2].median_deg + 0.02, e[i].median_deg) << object << " vs " << i;
    }
    EXPECT_LT(e[2].flagged_fraction, 0.01) << object;
  }
}

}  // namespace
}  // namespace impasto::estimator
