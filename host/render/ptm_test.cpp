// The PTM fit against closed forms: a pixel whose response is itself a biquadratic in
// (l_u, l_v) is reproduced exactly at unseen lights; a Lambertian pixel is not (the PTM's
// known limit), and too few or degenerate lights are errors.
#include <cmath>

#include <gtest/gtest.h>

#include "render/ptm.h"

namespace impasto::render {
namespace {

Eigen::Vector3d Dir(double az_deg, double el_deg) {
  const double a = az_deg * M_PI / 180, e = el_deg * M_PI / 180;
  return {std::cos(e) * std::cos(a), std::cos(e) * std::sin(a), std::sin(e)};
}

std::vector<Eigen::Vector3d> BoothLights() {
  std::vector<Eigen::Vector3d> l{Dir(0, 90)};
  for (int k = 0; k < 8; ++k) l.push_back(Dir(45.0 * k, 45));
  return l;
}

TEST(PtmTest, ReproducesABiquadraticExactlyAtUnseenLights) {
  const double coef[3][6] = {{0.1, -0.2, 0.05, 0.3, -0.1, 0.5},
                             {0.0, 0.1, 0.2, -0.3, 0.2, 0.4},
                             {-0.1, 0.0, 0.0, 0.1, 0.1, 0.2}};
  auto value = [&](int c, const Eigen::Vector3d& l) {
    return Ptm::Basis(l).dot(Eigen::Map<const Eigen::Matrix<double, 6, 1>>(coef[c]));
  };
  std::vector<imaging::ImageF> frames;
  const auto lights = BoothLights();
  for (const auto& l : lights) {
    imaging::ImageF f(3, 2, 3);
    for (size_t p = 0; p < 6; ++p) {
      for (int c = 0; c < 3; ++c) f.data()[3 * p + c] = static_cast<float>(value(c, l) * (1 + p));
    }
    frames.push_back(f);
  }
  auto ptm = Ptm::Fit(frames, lights);
  ASSERT_TRUE(ptm.ok()) << ptm.error().ToString();
  const Eigen::Vector3d unseen = Dir(100, 30);
  const imaging::ImageF pred = ptm->Predict(unseen);
  for (size_t p = 0; p < 6; ++p) {
    for (int c = 0; c < 3; ++c) {
      // float coefficients and pseudo-inverse: ~1e-6 relative on values of order 1.
      EXPECT_NEAR(pred.data()[3 * p + c], value(c, unseen) * (1 + p), 1e-5) << p << "," << c;
    }
  }
}

TEST(PtmTest, LambertianPixelIsOnlyApproximated) {
  const auto lights = BoothLights();
  std::vector<imaging::ImageF> frames;
  const Eigen::Vector3d n = Eigen::Vector3d(0.3, -0.2, 0.93).normalized();
  for (const auto& l : lights) frames.emplace_back(1, 1, 3, static_cast<float>(n.dot(l)));
  auto ptm = Ptm::Fit(frames, lights);
  ASSERT_TRUE(ptm.ok());
  const Eigen::Vector3d unseen = Dir(20, 20);
  const double err = std::abs(ptm->Predict(unseen).at(0, 0, 0) - n.dot(unseen));
  // n·l = n_x l_u + n_y l_v + n_z √(1 − l_u² − l_v²) is not biquadratic: a visible error at
  // low elevation, outside the fitted ring (measured ≈ 0.05; a bug giving 0 or > 0.3 fails).
  EXPECT_GT(err, 1e-3);
  EXPECT_LT(err, 0.3);
}

TEST(PtmTest, TooFewOrDegenerateLightsAreErrors) {
  std::vector<imaging::ImageF> frames(5, imaging::ImageF(2, 2, 3, 0.5f));
  std::vector<Eigen::Vector3d> lights(5, Dir(0, 90));
  EXPECT_FALSE(Ptm::Fit(frames, lights).ok());
  frames.resize(9, imaging::ImageF(2, 2, 3, 0.5f));
  lights.assign(9, Dir(0, 45));  // all the same light: rank 1
  auto r = Ptm::Fit(frames, lights);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("condition"), std::string::npos);
}

}  // namespace
}  // namespace impasto::render
