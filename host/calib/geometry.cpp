#include "calib/geometry.h"

#include <cmath>
#include <string>

#include <Eigen/Dense>

namespace impasto::calib {

Status ValidateCamera(const CameraModel& camera) {
  if (camera.width_px <= 0 || camera.height_px <= 0) {
    return MakeError(ErrorCode::kInvalidArgument, "image size must be positive", "camera.size");
  }
  if (!(camera.pixel_pitch_mm > 0.0) || !std::isfinite(camera.pixel_pitch_mm)) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "pixel pitch on the canvas must be a positive number of mm",
                     "camera.pixel_pitch_mm");
  }
  if (!std::isfinite(camera.camera_distance_mm) || camera.camera_distance_mm < 0.0) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "camera distance must be >= 0 mm (0 = orthographic)",
                     "camera.camera_distance_mm");
  }
  return OkStatus();
}

Ray PixelRay(const CameraModel& camera, const Eigen::Vector2d& pixel) {
  const double dx = pixel.x() - camera.cx();
  const double dy = pixel.y() - camera.cy();
  if (camera.orthographic()) {
    return Ray{Eigen::Vector3d(dx * camera.pixel_pitch_mm, -dy * camera.pixel_pitch_mm,
                               kOrthoOriginZ_mm),
               Eigen::Vector3d(0.0, 0.0, -1.0)};
  }
  // Pinhole at (0, 0, D): pixel offset / f is the ray's slope; image v grows downward.
  const double f = camera.focal_px();
  const Eigen::Vector3d d = Eigen::Vector3d(dx / f, -dy / f, -1.0).normalized();
  return Ray{Eigen::Vector3d(0.0, 0.0, camera.camera_distance_mm), d};
}

Eigen::Vector2d Project(const CameraModel& camera, const Eigen::Vector3d& p) {
  if (camera.orthographic()) {
    return {camera.cx() + p.x() / camera.pixel_pitch_mm,
            camera.cy() - p.y() / camera.pixel_pitch_mm};
  }
  const double depth = camera.camera_distance_mm - p.z();
  const double f = camera.focal_px();
  return {camera.cx() + f * p.x() / depth, camera.cy() - f * p.y() / depth};
}

std::optional<Eigen::Vector3d> IntersectSphere(const Ray& ray, const Eigen::Vector3d& centre_mm,
                                               double radius_mm) {
  // |o + t d − c|² = R² with |d| = 1: t² + 2 t d·(o − c) + |o − c|² − R² = 0.
  const Eigen::Vector3d oc = ray.origin - centre_mm;
  const double b = ray.direction.dot(oc);
  const double c = oc.squaredNorm() - radius_mm * radius_mm;
  const double disc = b * b - c;
  if (disc < 0.0) return std::nullopt;
  // The nearer root, computed without cancellation (b < 0 when the sphere is ahead).
  const double t = -b - std::sqrt(disc);
  if (t < 0.0) return std::nullopt;
  return ray.origin + t * ray.direction;
}

Eigen::Vector3d MirrorLightDirection(const Eigen::Vector3d& normal, const Eigen::Vector3d& view) {
  return (2.0 * normal.dot(view) * normal - view).normalized();
}

Eigen::Vector3d SphereCentreFromOutline(const CameraModel& camera, const SphereOutline& outline,
                                        double radius_mm, double base_z_mm) {
  if (camera.orthographic()) {
    const Ray r = PixelRay(camera, outline.centre_px);
    return {r.origin.x(), r.origin.y(), base_z_mm + radius_mm};
  }
  const Eigen::Vector2d axis(std::cos(outline.major_angle_rad), std::sin(outline.major_angle_rad));
  const Eigen::Vector3d r1 = PixelRay(camera, outline.centre_px + outline.semi_major_px * axis)
                                 .direction;
  const Eigen::Vector3d r2 = PixelRay(camera, outline.centre_px - outline.semi_major_px * axis)
                                 .direction;
  const Eigen::Vector3d bisector = (r1 + r2).normalized();
  const double half_angle_rad = 0.5 * std::atan2(r1.cross(r2).norm(), r1.dot(r2));
  const double distance_mm = radius_mm / std::sin(half_angle_rad);
  return Eigen::Vector3d(0.0, 0.0, camera.camera_distance_mm) + distance_mm * bisector;
}

double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b)) * 180.0 / M_PI;
}

Result<RayIntersection> IntersectRays(const std::vector<Ray>& rays, double min_angle_deg) {
  if (rays.size() < 2) {
    return MakeError(ErrorCode::kNumerical,
                     "a lamp position needs at least two sphere observations (got " +
                         std::to_string(rays.size()) + ")");
  }
  RayIntersection out;
  for (size_t i = 0; i < rays.size(); ++i) {
    for (size_t j = i + 1; j < rays.size(); ++j) {
      out.max_ray_angle_deg =
          std::max(out.max_ray_angle_deg, AngleDeg(rays[i].direction, rays[j].direction));
    }
  }
  if (out.max_ray_angle_deg < min_angle_deg) {
    return MakeError(ErrorCode::kNumerical,
                     "the rays toward the lamp are nearly parallel (widest angle " +
                         std::to_string(out.max_ray_angle_deg) + " deg < " +
                         std::to_string(min_angle_deg) +
                         " deg): the lamp is too far for its position to be fitted; move the "
                         "spheres further apart or treat the lamp as distant");
  }
  // Normal equations Σ P_k X = Σ P_k o_k with the projector P_k = I − d_k d_kᵀ.
  Eigen::Matrix3d a = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  for (const Ray& r : rays) {
    const Eigen::Matrix3d p = Eigen::Matrix3d::Identity() - r.direction * r.direction.transpose();
    a += p;
    b += p * r.origin;
  }
  out.point_mm = a.ldlt().solve(b);
  if (!out.point_mm.allFinite()) {
    return MakeError(ErrorCode::kNumerical, "the ray intersection is singular");
  }
  double sum_sq = 0.0;
  for (const Ray& r : rays) {
    const Eigen::Vector3d w = out.point_mm - r.origin;
    if (w.dot(r.direction) <= 0.0) {
      return MakeError(ErrorCode::kNumerical,
                       "the fitted lamp position lies behind a sphere: the highlights are not "
                       "consistent with one lamp");
    }
    const double d = (w - w.dot(r.direction) * r.direction).norm();
    out.residuals_mm.push_back(d);
    sum_sq += d * d;
    out.max_residual_mm = std::max(out.max_residual_mm, d);
  }
  out.rms_residual_mm = std::sqrt(sum_sq / static_cast<double>(rays.size()));
  return out;
}

}  // namespace impasto::calib
