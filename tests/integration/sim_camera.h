// The calibration tools' camera model for a simulated scene: the same sensor size, pixel
// pitch and camera distance the simulator rendered with (shared by the calibration suites).
#pragma once

#include "calib/geometry.h"
#include "sim/scene.h"

namespace impasto::integration {

inline calib::CameraModel CameraOf(const sim::SceneConfig& c) {
  calib::CameraModel cam;
  cam.width_px = c.width;
  cam.height_px = c.height;
  cam.pixel_pitch_mm = c.pixel_pitch_mm;
  cam.camera_distance_mm = c.camera_distance_mm;
  return cam;
}

}  // namespace impasto::integration
