// The viewpoint: orthographic straight down the canvas normal (the booth camera, the
// default), or a pinhole camera anywhere in front of the canvas looking at its centre.
#pragma once

#include <string_view>

#include <Eigen/Core>

#include "common/result.h"
#include "render/scene.h"

namespace impasto::render {

struct View {
  bool orthographic = true;
  double azimuth_deg = 0.0;    // around the canvas normal, 0 = +x (right), 90 = +y (up)
  double elevation_deg = 90.0; // above the canvas plane; 90 = on the normal
  double distance_mm = 0.0;    // from the canvas centre; 0 = fit the canvas in the frame
  double fov_deg = 40.0;       // full angle across the larger image side
};

// "ortho" or "az=..,el=..[,dist=..][,fov=..]".  A viewpoint at or behind the canvas plane
// (el ≤ 0) is an error: the painting's back is not in the archive.
Result<View> ParseView(std::string_view spec);

// Output sizes the renderer accepts: 1..32768 per side and at most 2^28 pixels (a float
// frame of 3 GiB); anything else is a typo, not a picture.
Status ValidateOutputSize(int width, int height, const std::string& where);
// "WxH", e.g. "3840x2160".
Result<Eigen::Vector2i> ParseSize(std::string_view spec);

class Camera {
 public:
  static Result<Camera> Create(const View& view, double canvas_width_mm, double canvas_height_mm,
                               int width_px, int height_px);

  // The ray through continuous pixel coordinates (px, py), (0, 0) the top-left corner of the
  // image and (W, H) the bottom-right.
  Ray Generate(double px, double py) const {
    if (orthographic_) {
      return Ray{origin_mm_ + (px - 0.5 * width_) * pitch_mm_ * right_ -
                     (py - 0.5 * height_) * pitch_mm_ * up_,
                 forward_};
    }
    const double sx = (2.0 * px / width_ - 1.0) * half_x_;
    const double sy = (1.0 - 2.0 * py / height_) * half_y_;
    return Ray{origin_mm_, (forward_ + sx * right_ + sy * up_).normalized()};
  }

  // Unit vector from a canvas point toward the viewer.
  Eigen::Vector3d ToViewer(const Eigen::Vector3d& p_mm) const {
    return orthographic_ ? Eigen::Vector3d(-forward_) : Eigen::Vector3d((origin_mm_ - p_mm).normalized());
  }

  bool orthographic() const { return orthographic_; }
  const Eigen::Vector3d& position_mm() const { return origin_mm_; }
  int width_px() const { return width_; }
  int height_px() const { return height_; }

 private:
  bool orthographic_ = true;
  int width_ = 0, height_ = 0;
  Eigen::Vector3d origin_mm_ = Eigen::Vector3d::Zero();  // image centre (ortho) or pinhole
  Eigen::Vector3d forward_{0, 0, -1}, right_{1, 0, 0}, up_{0, 1, 0};
  double pitch_mm_ = 1.0;               // orthographic: mm per output pixel
  double half_x_ = 0.0, half_y_ = 0.0;  // perspective: tan of the half angles
};

}  // namespace impasto::render
