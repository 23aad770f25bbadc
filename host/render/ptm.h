// Polynomial Texture Maps (Malzbender, Gelb, Wolters, "Polynomial Texture Maps",
// SIGGRAPH 2001, eq. 2): per pixel and channel, the biquadratic
//   L(l_u, l_v) = a0 l_u² + a1 l_v² + a2 l_u l_v + a3 l_u + a4 l_v + a5
// in the projection (l_u, l_v) of the unit light direction onto the image plane, fitted by
// least squares to the captured frames.  The format conservators use today; here the
// baseline the renderer's held-out-light prediction is compared against (issue item 7).
#pragma once

#include <vector>

#include <Eigen/Core>

#include "common/result.h"
#include "imaging/image.h"

namespace impasto::render {

class Ptm {
 public:
  // `frames`: same-size 3-channel float images (linear), one per direction in `lights`
  // (unit vectors toward the lamp, z toward the camera).  Needs ≥ 6 lights whose
  // biquadratic design matrix is well conditioned (an error otherwise: a ring of lights at
  // one elevation plus the axis light is fine).
  static Result<Ptm> Fit(const std::vector<imaging::ImageF>& frames,
                         const std::vector<Eigen::Vector3d>& lights);

  // The fitted image under a new light direction (unit, z > 0).
  imaging::ImageF Predict(const Eigen::Vector3d& light) const;

  // The 6 basis values of eq. 2 at light direction l.
  static Eigen::Matrix<double, 6, 1> Basis(const Eigen::Vector3d& l);

  int width() const { return width_; }
  int height() const { return height_; }

 private:
  int width_ = 0, height_ = 0;
  std::vector<float> coefficients_;  // per pixel, per channel, 6 values
};

}  // namespace impasto::render
