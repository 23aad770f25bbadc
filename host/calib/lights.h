// `impasto calibrate lights`: light directions and lamp positions from mirror spheres.
//
// Each lamp's frame shows one or more chrome spheres of known diameter.  On every sphere the
// highlight's normal bisects the view and light directions, so l = 2 (n·v) n − v (geometry.h).
// One sphere gives a direction; two or more (several spheres in the frame, or one sphere
// moved between frames of the same lamp) give rays from their highlights toward the lamp,
// whose least-squares intersection is the lamp's position: the near-light model, with
// per-pixel directions and 1/r² falloff.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "calib/geometry.h"
#include "calib/sphere.h"
#include "common/result.h"
#include "imaging/image.h"

namespace impasto::calib {

struct LightFrame {
  std::string file;   // as found in the directory (names errors)
  std::string lamp;   // lamp the frame belongs to
  imaging::ImageF luminance;  // Luminance(), 1 = white level
  // Where the spheres stood: frames with the same placement share the spheres' outlines,
  // which are found once on the brightest-of image over those frames (each lamp's cast
  // shadows and highlights move, the spheres do not).  "" = the only placement.
  std::string placement;
  // ClipLuminance() of the frame: below it no channel is clipped (the highlight's skirt).
  double clip_luminance = 1.0;
};

struct LightsOptions {
  CameraModel camera;
  double sphere_diameter_mm = 25.4;  // a common 1-inch chrome ball
  double sphere_base_z_mm = 0.0;     // orthographic only: the plane the spheres rest on
  SphereDetectOptions detect;
  // Fit a position only when the rays spread at least this much; a lamp far away (rays
  // nearly parallel) is reported as a direction only.  3° is about 6 times the direction
  // noise of a sphere 40 px across, and a lamp 7 m away from spheres 0.36 m apart.
  double min_ray_angle_deg = 3.0;
};

struct SphereSample {
  std::string frame;
  int sphere_index = 0;
  SphereOutline outline;
  Eigen::Vector2d highlight_px{0.0, 0.0};
  bool highlight_fitted = false;  // from the skirt fit (else the centroid: highlight.cpp)
  Eigen::Vector3d centre_mm{0.0, 0.0, 0.0};   // sphere centre, canvas frame
  Eigen::Vector3d surface_mm{0.0, 0.0, 0.0};  // the highlight point on the sphere
  Eigen::Vector3d direction{0.0, 0.0, 1.0};   // unit, from the highlight toward the lamp
};

struct LampCalibration {
  std::string name;
  // Direction toward the lamp at the canvas centre (from the position when fitted, else the
  // mean of the spheres' directions).
  Eigen::Vector3d direction{0.0, 0.0, 1.0};
  std::optional<Eigen::Vector3d> position_mm;
  double rms_residual_mm = 0.0;   // ray-to-position distances (when a position is fitted)
  double max_residual_mm = 0.0;
  double direction_spread_deg = 0.0;  // widest angle between the spheres' directions
  std::string note;                   // why no position was fitted, when none was
  std::vector<SphereSample> samples;
};

struct LightCalibration {
  CameraModel camera;
  double sphere_diameter_mm = 0.0;
  std::vector<LampCalibration> lamps;  // in the order the lamps were first seen
};

Result<LightCalibration> CalibrateLights(const std::vector<LightFrame>& frames,
                                         const LightsOptions& options);

// Reads every image in `dir` (png, tif, tiff, jpg, jpeg, exr; sorted by name).  The lamp is the
// file's stem up to an '@', the placement what follows it (TOP.png; or TOP@1.png, AZ045@1.png,
// TOP@2.png, AZ045@2.png for spheres moved between two rounds of the lamps); files whose stem
// starts with "dark" are skipped.  A directory holding a stack manifest (manifest.json, as
// `impasto simulate --scene sphere` writes) is read as a stack instead: its lamp names, and
// its pixel pitch and camera distance where `camera` has none.  Images are
// converted to luminance with `white_level` = 1.  Also fills options->camera's image size.
Result<std::vector<LightFrame>> ReadLightFrames(const std::filesystem::path& dir,
                                                double white_level, CameraModel* camera);

// The rig's light file (JSON): camera model, sphere size, per lamp direction, position,
// residuals and the per-sphere observations.  Written atomically.
Status WriteLightsJson(const LightCalibration& cal, const std::filesystem::path& path);
Result<LightCalibration> ReadLightsJson(const std::filesystem::path& path);

}  // namespace impasto::calib
