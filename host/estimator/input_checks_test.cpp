// What the estimator refuses before or after the work, and what it says it assumed:
//   a lamp set that cannot determine a normal (fewer than 3, all one direction, all in one
//   plane through the surface point) is refused before any pixel is touched, with its
//   condition number;
//   a result that is mostly invalid is an error unless the caller allows it;
//   every default taken for lack of data (camera, lamp spectrum) is listed.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "estimator/estimator.h"
#include "estimator/estimator_test_util.h"

namespace impasto::estimator {
namespace {

using testing_util::BoothLights;
using testing_util::RenderStack;
using testing_util::SynthOptions;

SynthOptions Small() {
  SynthOptions o;
  o.width = 16;
  o.height = 16;
  return o;
}

TEST(LightGeometry, NineLampsOfOneDirectionAreRefusedWithTheirConditionNumber) {
  SynthOptions o = Small();
  o.lights.assign(9, Eigen::Vector3d(0.0, 0.0, 1.0));
  auto r = Estimate(RenderStack(o), {});
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, ErrorCode::kInvalidArgument);
  EXPECT_EQ(r.error().where, "lamp directions");
  EXPECT_NE(r.error().message.find("condition number inf"), std::string::npos) << r.error().message;
}

// Lamps all at the horizon: their directions lie in the canvas plane (rank 2).
TEST(LightGeometry, LampsAllInOnePlaneThroughTheSurfaceAreRefused) {
  imaging::Stack s = RenderStack(Small());
  for (size_t i = 0; i < s.frames.size(); ++i) {
    const double a = 2.0 * M_PI * static_cast<double>(i) / static_cast<double>(s.frames.size());
    s.frames[i].lamp.direction = Eigen::Vector3d(std::cos(a), std::sin(a), 0.0);
  }
  const Status st = CheckLightGeometry(s);
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.error().message.find("condition number"), std::string::npos);
}

TEST(LightGeometry, FewerThanThreeLampsAreRefused) {
  SynthOptions o = Small();
  o.lights = {BoothLights()[0], BoothLights()[1]};
  const Status st = CheckLightGeometry(RenderStack(o));
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.error().message.find("at least 3"), std::string::npos) << st.error().message;
}

// The booth's rig, TOP + 8 azimuths at 45°: LᵀL = diag(2, 2, 5) (Σx² = Σy² = 8·½·½, Σz² =
// 1 + 8·½), so cond(L) = √(5/2) exactly.
TEST(LightGeometry, TheBoothRigHasItsClosedFormConditionAndPasses) {
  SynthOptions o = Small();
  const imaging::Stack s = RenderStack(o);
  EXPECT_NEAR(LightSetCondition(s), std::sqrt(2.5), 1e-12);
  EXPECT_TRUE(CheckLightGeometry(s).ok());
}

// Three lamps at 30° incidence: 30° of azimuth apart (cond 35) still determine a normal;
// 5° apart (cond 1286) do not, for any noise a camera has.
TEST(LightGeometry, CloseLampsPassUntilTheirConditionPassesTheLimit) {
  auto three = [](double step_deg) {
    SynthOptions o = Small();
    o.lights.clear();
    for (int k = 0; k < 3; ++k) {
      const double t = 30.0 * M_PI / 180.0, az = k * step_deg * M_PI / 180.0;
      o.lights.push_back({std::sin(t) * std::cos(az), std::sin(t) * std::sin(az), std::cos(t)});
    }
    return RenderStack(o);
  };
  EXPECT_NEAR(LightSetCondition(three(30.0)), 35.01, 0.01);
  EXPECT_TRUE(CheckLightGeometry(three(30.0)).ok());
  EXPECT_NEAR(LightSetCondition(three(5.0)), 1285.8, 0.1);
  EXPECT_FALSE(CheckLightGeometry(three(5.0)).ok());
}

// All frames black: no pixel has a valid estimate.  An error naming why, unless allowed.
TEST(InvalidResult, AMostlyInvalidEstimateIsAnErrorUnlessAllowed) {
  SynthOptions o = Small();
  o.exposure_codes = 0.0;
  const imaging::Stack s = RenderStack(o);
  EstimatorOptions opt;
  opt.fit_specular = false;
  auto r = Estimate(s, opt);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, ErrorCode::kNumerical);
  EXPECT_NE(r.error().message.find("100.0 % of the pixels have no valid estimate"), std::string::npos)
      << r.error().message;
  opt.max_invalid_fraction = 1.0;
  auto allowed = Estimate(s, opt);
  ASSERT_TRUE(allowed.ok()) << allowed.error().ToString();
  EXPECT_TRUE(testing_util::AllFinite(allowed->archive));
}

TEST(Assumptions, DefaultsTakenForLackOfDataAreListedAndReported) {
  EstimatorOptions opt;
  opt.fit_specular = false;
  auto r = Estimate(RenderStack(Small()), opt);  // no camera, no lamp SPD
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  ASSERT_EQ(r->assumptions.size(), 2u);
  EXPECT_EQ(r->assumptions[0].rfind("camera:", 0), 0u) << r->assumptions[0];
  EXPECT_EQ(r->assumptions[1].rfind("lamp spectrum:", 0), 0u) << r->assumptions[1];
  const auto j = nlohmann::json::parse(r->report_json);
  ASSERT_TRUE(j.contains("assumptions"));
  EXPECT_EQ(j["assumptions"].size(), 2u);
  // A camera named by the options is not an assumption.
  opt.camera = spectral::kDefaultCamera;
  auto named = Estimate(RenderStack(Small()), opt);
  ASSERT_TRUE(named.ok());
  EXPECT_EQ(named->assumptions.size(), 1u);
}

}  // namespace
}  // namespace impasto::estimator
