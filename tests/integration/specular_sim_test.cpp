// Regression test for the varnish lobe on the simulator's painting (estimator issue: "γ within
// 5 % and β within 10 % of truth on the default virtual painting").  The fit used to return
// γ ≈ 0.295 rad, β ≈ 6.8 against the truth 0.07 rad, 40 — on synthetic samples made with
// render/reflection.h it was exact.  Measured on the default 1000×800 painting (seed 1,
// realistic noise), each fault put back alone into the fixed estimator:
//   1. normals blurred (σ = 1.5 px) before φ, which turns the stroke ridges and walls that
//      carry the highlights by more than the lobe's width: γ 0.0651, β 23.8;
//   2. φ from the lamp directions at the canvas centre, while the booth's lamps are 1 m away
//      (up to ~7° off at the corners of a 200 × 160 mm painting): γ 0.0778, β 27.4;
//   3. ExtractHighlight dropping candidates with ‖ρ_S‖/√3 < 0.01, so far-tail φ bins held
//      only their noise peaks and passed the median test: no effect alone, γ 0.0953 with 1.
// Fixed: γ 0.0702 (+0.3 %), β 37.6 (−6.0 %).  Here a 400 × 300 painting (80 × 60 mm at
// 0.2 mm) is simulated in-process with realistic sensor noise and reconstructed with the
// default options.
#include <cmath>
#include <cstdio>

#include <gtest/gtest.h>

#include "estimator/estimator.h"
#include "sim/scene.h"
#include "sim/simulate.h"

namespace impasto {
namespace {

TEST(SpecularSim, DefaultPaintingRecoversGammaAndBetaOfTheVarnish) {
  sim::SceneConfig config;  // the default painting, booth9 rig, lamps 1000 mm, CIE A
  config.width = 400;
  config.height = 300;
  config.seed = 1;
  ASSERT_TRUE(sim::ApplyNoisePreset("realistic", &config.sensor).ok());
  config.noise = "realistic";
  config.write_clean = false;
  auto sim = sim::Simulate(config);
  ASSERT_TRUE(sim.ok()) << sim.error().ToString();

  estimator::EstimatorOptions options;
  auto est = estimator::Estimate(sim->stack, options);
  ASSERT_TRUE(est.ok()) << est.error().ToString();
  const archive::SpecularLobe& lobe = est->archive.specular;
  ASSERT_TRUE(lobe.present) << lobe.reason;
  std::printf("lobe: %s\n", lobe.reason.c_str());
  const double gamma_err = lobe.gamma_rad / config.gamma_rad - 1.0;
  const double beta_err = lobe.beta / config.beta - 1.0;
  std::printf("gamma %.5f rad (%+.1f %%), beta %.3f (%+.1f %%)\n", lobe.gamma_rad,
              100.0 * gamma_err, lobe.beta, 100.0 * beta_err);
  // Tolerances: measured on this small stack γ +4.1 %, β −11.6 % (the residual bias comes
  // from the estimated normals' own error, ~0.6° mean, which spreads a 4° lobe, and from
  // clipped peaks being censored; fewer lobe pixels than at 1000×800).  The bounds leave room
  // for that and catch faults 1 and 2 above: on this stack fault 1 alone makes the fit
  // decline ("γ undetermined", 0.21 ± 0.07 rad), fault 2 alone gives γ +8.9 %, β −19.9 %.
  // The run is deterministic (fixed seed), so the 3.4 % margin on β is not a flake margin.
  EXPECT_NEAR(gamma_err, 0.0, 0.10);
  EXPECT_NEAR(beta_err, 0.0, 0.15);
  EXPECT_NEAR(lobe.refractive_index, config.refractive_index, 1e-12);  // n is fixed (§5.2)
}

}  // namespace
}  // namespace impasto
