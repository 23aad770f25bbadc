#include "render/response.h"

namespace impasto::render {

ResponseSet CieXyzResponse(const spectral::Cmfs& cmfs) {
  return ResponseSet{"CIE 1931 2deg", {cmfs.x, cmfs.y, cmfs.z}, Normalisation::kLuminance};
}

ResponseSet CameraResponse(const spectral::CameraSensitivities& camera) {
  return ResponseSet{camera.name, camera.rgb, Normalisation::kPerChannel};
}

double SumProduct(const spectral::Spectrum& a, const spectral::Spectrum& b) {
  double s = 0.0;
  for (int i = 0; i < spectral::kNumSamples; ++i) s += a[i] * b[i];
  return s * spectral::kStepNm;
}

Eigen::Vector3d LampNormalisation(const ResponseSet& response, const spectral::Spectrum& spd) {
  Eigen::Vector3d k = Eigen::Vector3d::Zero();
  auto inverse = [](double x) { return x > 0.0 ? 1.0 / x : 0.0; };
  if (response.normalisation == Normalisation::kLuminance) {
    k.setConstant(inverse(SumProduct(spd, response.curves[1])));
  } else {
    for (int i = 0; i < 3; ++i) k[i] = inverse(SumProduct(spd, response.curves[i]));
  }
  return k;
}

LampOperators MakeLampOperators(const ResponseSet& response, const spectral::Spectrum& spd,
                                const std::array<spectral::Spectrum, 3>& basis) {
  const Eigen::Vector3d k = LampNormalisation(response, spd);
  LampOperators ops;
  for (int i = 0; i < 3; ++i) {
    spectral::Spectrum ec;  // E(λ) c_i(λ)
    for (int w = 0; w < spectral::kNumSamples; ++w) ec[w] = spd[w] * response.curves[i][w];
    double total = 0.0;
    for (int w = 0; w < spectral::kNumSamples; ++w) total += ec[w];
    ops.specular[i] = k[i] * total * spectral::kStepNm;
    for (int c = 0; c < 3; ++c) ops.diffuse(i, c) = k[i] * SumProduct(ec, basis[c]);
  }
  return ops;
}

}  // namespace impasto::render
