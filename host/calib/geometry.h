// Camera and mirror-sphere geometry for light calibration.
//
// Frames: the canvas frame of imaging/stack.h — origin at the canvas centre, x right, y up,
// z toward the camera, the painting in the plane z = 0, millimetres.  Image pixels follow
// OpenCV: pixel (u, v) has its centre at integer coordinates, v grows downward.
#pragma once

#include <optional>
#include <vector>

#include <Eigen/Core>

#include "common/result.h"

namespace impasto::calib {

// The booth camera looks straight down the canvas normal (METHOD.md §2).
struct CameraModel {
  int width_px = 0;
  int height_px = 0;
  double pixel_pitch_mm = 0.0;      // size of one pixel on the canvas plane z = 0
  double camera_distance_mm = 0.0;  // centre of projection above the canvas; 0 = orthographic
  // Principal point (the canvas centre's image); negative = the image centre.
  double cx_px = -1.0;
  double cy_px = -1.0;

  bool orthographic() const { return camera_distance_mm <= 0.0; }
  double cx() const { return cx_px >= 0.0 ? cx_px : 0.5 * (width_px - 1); }
  double cy() const { return cy_px >= 0.0 ? cy_px : 0.5 * (height_px - 1); }
  // Focal length in pixels: a pinhole at height D sees pitch p on z = 0 as one pixel.
  double focal_px() const { return camera_distance_mm / pixel_pitch_mm; }
};

// Checks that the model can be used (positive sizes, finite values); names the field.
Status ValidateCamera(const CameraModel& camera);

struct Ray {
  Eigen::Vector3d origin;
  Eigen::Vector3d direction;  // unit
};

// The viewing ray through a pixel, pointing away from the camera (into the scene).  For an
// orthographic camera the origin is placed far above the canvas (kOrthoOriginZ_mm).
Ray PixelRay(const CameraModel& camera, const Eigen::Vector2d& pixel);
// Projection of a point of the canvas frame into the image.
Eigen::Vector2d Project(const CameraModel& camera, const Eigen::Vector3d& point_mm);

inline constexpr double kOrthoOriginZ_mm = 1.0e5;

// Nearest intersection of a ray with a sphere, or nullopt when the ray misses it.
std::optional<Eigen::Vector3d> IntersectSphere(const Ray& ray, const Eigen::Vector3d& centre_mm,
                                               double radius_mm);

// Mirror reflection: the light direction l that a mirror with unit normal n sends toward the
// unit view direction v (from the surface to the camera): l = 2 (n·v) n − v.  The normal at a
// highlight bisects v and l (the paper's q of eq. 10 with φ = 0).
Eigen::Vector3d MirrorLightDirection(const Eigen::Vector3d& normal, const Eigen::Vector3d& view);

// The outline of a sphere in the image, as fitted (an ellipse; a circle when orthographic).
struct SphereOutline {
  Eigen::Vector2d centre_px{0.0, 0.0};
  double semi_major_px = 0.0;
  double semi_minor_px = 0.0;
  double major_angle_rad = 0.0;  // direction of the major axis in the image
  double fit_rms_px = 0.0;       // RMS distance of the edge points to the fitted outline
  int edge_points = 0;
  double radius_px() const { return 0.5 * (semi_major_px + semi_minor_px); }
};

// The sphere's centre in the canvas frame from its outline.
//  * Perspective: the outline is the image of the cone of rays tangent to the sphere; the
//    ends of the major axis are the two tangent rays in the plane through the optical axis,
//    symmetric about the ray to the centre, so the centre lies along their bisector at
//    distance R / sin(half-angle).  Exact for a pinhole camera.
//  * Orthographic: the centre's x, y follow from the pixel position; its height is not
//    observable, so the sphere is taken to rest on a plane at base_z_mm (centre at base + R).
Eigen::Vector3d SphereCentreFromOutline(const CameraModel& camera, const SphereOutline& outline,
                                        double radius_mm, double base_z_mm);

// Least-squares point closest to several rays (minimises Σ_k ‖(I − d_k d_kᵀ)(X − o_k)‖²).
struct RayIntersection {
  Eigen::Vector3d point_mm;
  std::vector<double> residuals_mm;  // perpendicular distance of each ray to the point
  double rms_residual_mm = 0.0;
  double max_residual_mm = 0.0;
  double max_ray_angle_deg = 0.0;  // widest angle between two of the rays
};
// Errors (kNumerical) when fewer than two rays, when the rays are too close to parallel for
// a trustworthy point (widest angle below min_angle_deg), or when the point lies behind a ray.
Result<RayIntersection> IntersectRays(const std::vector<Ray>& rays, double min_angle_deg);

// Angle between two vectors, degrees (robust near 0 and 180 degrees: atan2 of |a×b|, a·b).
double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b);

}  // namespace impasto::calib
