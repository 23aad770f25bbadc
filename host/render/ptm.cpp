#include "render/ptm.h"

#include <string>

#include <Eigen/QR>
#include <Eigen/SVD>
#include <tbb/parallel_for.h>

namespace impasto::render {

Eigen::Matrix<double, 6, 1> Ptm::Basis(const Eigen::Vector3d& l) {
  const double u = l.x(), v = l.y();
  Eigen::Matrix<double, 6, 1> b;
  b << u * u, v * v, u * v, u, v, 1.0;
  return b;
}

Result<Ptm> Ptm::Fit(const std::vector<imaging::ImageF>& frames,
                     const std::vector<Eigen::Vector3d>& lights) {
  const int n = static_cast<int>(frames.size());
  if (n < 6 || lights.size() != frames.size()) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "a 6-coefficient PTM needs at least 6 frames with one light each, got " +
                         std::to_string(n),
                     "PTM fit");
  }
  for (int j = 0; j < n; ++j) {
    if (!frames[j].SameShape(frames[0]) || frames[j].channels() != 3) {
      return MakeError(ErrorCode::kInvalidArgument, "frames differ in size or are not RGB",
                       "PTM frame " + std::to_string(j + 1));
    }
  }
  Eigen::MatrixXd a(n, 6);
  for (int j = 0; j < n; ++j) a.row(j) = Basis(lights[static_cast<size_t>(j)].normalized()).transpose();
  // The same design matrix for every pixel: one pseudo-inverse, then 6×n per pixel.
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(a, Eigen::ComputeThinU | Eigen::ComputeThinV);
  const Eigen::VectorXd sv = svd.singularValues();
  if (!(sv(5) > 1e-6 * sv(0))) {
    return MakeError(ErrorCode::kNumerical,
                     "the lights do not determine a biquadratic (condition " +
                         std::to_string(sv(0) / std::max(sv(5), 1e-300)) + ")",
                     "PTM fit");
  }
  const Eigen::MatrixXd pinv = svd.solve(Eigen::MatrixXd::Identity(n, n));  // 6×n
  const Eigen::MatrixXf pinv_f = pinv.cast<float>();
  Ptm ptm;
  ptm.width_ = frames[0].width();
  ptm.height_ = frames[0].height();
  const size_t pixels = frames[0].pixel_count();
  ptm.coefficients_.assign(pixels * 3 * 6, 0.0f);
  tbb::parallel_for(size_t{0}, pixels, [&](size_t p) {
    Eigen::VectorXf obs(n);
    for (int c = 0; c < 3; ++c) {
      for (int j = 0; j < n; ++j) obs(j) = frames[static_cast<size_t>(j)].data()[3 * p + c];
      const Eigen::Matrix<float, 6, 1> coef = pinv_f * obs;
      for (int k = 0; k < 6; ++k) ptm.coefficients_[(p * 3 + c) * 6 + k] = coef(k);
    }
  });
  return ptm;
}

imaging::ImageF Ptm::Predict(const Eigen::Vector3d& light) const {
  const Eigen::Matrix<float, 6, 1> b = Basis(light.normalized()).cast<float>();
  imaging::ImageF out(width_, height_, 3);
  const size_t pixels = out.pixel_count();
  for (size_t p = 0; p < pixels; ++p) {
    for (int c = 0; c < 3; ++c) {
      const float* k = &coefficients_[(p * 3 + c) * 6];
      float v = 0.0f;
      for (int i = 0; i < 6; ++i) v += k[i] * b(i);
      out.data()[3 * p + c] = v;
    }
  }
  return out;
}

}  // namespace impasto::render
