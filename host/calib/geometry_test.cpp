#include "calib/geometry.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

namespace impasto::calib {
namespace {

CameraModel Perspective() {
  CameraModel c;
  c.width_px = 640, c.height_px = 480, c.pixel_pitch_mm = 0.6, c.camera_distance_mm = 1500.0;
  return c;
}

// A pixel's ray must pass through every point that projects onto that pixel (projection and
// back-projection are inverse; exact up to rounding, 1e-9 mm).
TEST(Geometry, PixelRayPassesThroughProjectedPoint) {
  for (const CameraModel& cam : {Perspective(), [] { auto c = Perspective(); c.camera_distance_mm = 0; return c; }()}) {
    const Eigen::Vector3d p(123.0, -77.0, 40.0);
    const Ray r = PixelRay(cam, Project(cam, p));
    const Eigen::Vector3d w = p - r.origin;
    EXPECT_LT((w - w.dot(r.direction) * r.direction).norm(), 1e-9);
  }
}

// Law of reflection: l and v make equal angles with n and lie in one plane with it
// (closed form; 1e-12).
TEST(Geometry, MirrorDirectionObeysLawOfReflection) {
  const Eigen::Vector3d n = Eigen::Vector3d(0.3, -0.2, 1.0).normalized();
  const Eigen::Vector3d v = Eigen::Vector3d(0.05, 0.1, 1.0).normalized();
  const Eigen::Vector3d l = MirrorLightDirection(n, v);
  EXPECT_NEAR(n.dot(l), n.dot(v), 1e-12);
  EXPECT_NEAR(n.cross(v).normalized().dot(l), 0.0, 1e-12);
  EXPECT_NEAR(((l + v).normalized() - n).norm(), 0.0, 1e-12);  // n bisects v and l
}

// The centre from a perspective outline: build the outline of a known sphere from its exact
// tangent cone, then recover the centre (1e-6 mm: only rounding).
TEST(Geometry, SphereCentreFromExactPerspectiveOutline) {
  const CameraModel cam = Perspective();
  const Eigen::Vector3d centre(150.0, -100.0, 12.7);
  const double radius_mm = 12.7;
  const Eigen::Vector3d eye(0.0, 0.0, cam.camera_distance_mm);
  const Eigen::Vector3d axis = (centre - eye).normalized();
  const double half = std::asin(radius_mm / (centre - eye).norm());
  // Meridional plane: contains the optical axis and the centre.
  const Eigen::Vector3d perp = axis.cross(Eigen::Vector3d::UnitZ()).normalized();
  const Eigen::Vector3d t1 = Eigen::AngleAxisd(half, perp) * axis;
  const Eigen::Vector3d t2 = Eigen::AngleAxisd(-half, perp) * axis;
  const Eigen::Vector2d e1 = Project(cam, eye + 1000.0 * t1), e2 = Project(cam, eye + 1000.0 * t2);
  SphereOutline o;
  o.centre_px = 0.5 * (e1 + e2);
  o.semi_major_px = o.semi_minor_px = 0.5 * (e1 - e2).norm();
  o.major_angle_rad = std::atan2((e1 - e2).y(), (e1 - e2).x());
  EXPECT_LT((SphereCentreFromOutline(cam, o, radius_mm, 0.0) - centre).norm(), 1e-6);
}

// Rays built through a known point meet there (1e-9 mm); parallel rays are refused.
TEST(Geometry, IntersectRaysRecoversPointAndRefusesParallelRays) {
  const Eigen::Vector3d lamp(400.0, 300.0, 600.0);
  std::vector<Ray> rays;
  for (const Eigen::Vector3d& o : {Eigen::Vector3d(-150, -100, 10), Eigen::Vector3d(150, -100, 10),
                                  Eigen::Vector3d(0, 100, 10)}) {
    rays.push_back({o, (lamp - o).normalized()});
  }
  auto fit = IntersectRays(rays, 1.0);
  ASSERT_TRUE(fit.ok()) << fit.error().ToString();
  EXPECT_LT((fit->point_mm - lamp).norm(), 1e-9);
  EXPECT_LT(fit->max_residual_mm, 1e-9);
  std::vector<Ray> parallel = {{{0, 0, 0}, {0, 0, 1}}, {{10, 0, 0}, {0, 0, 1}}};
  auto bad = IntersectRays(parallel, 1.0);
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.error().code, ErrorCode::kNumerical);
}

}  // namespace
}  // namespace impasto::calib
