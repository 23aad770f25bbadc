#include "render/scene.h"

#include <algorithm>
#include <cmath>
#include <string>

namespace impasto::render {

namespace {

}  // namespace

Result<Canvas> Canvas::FromArchive(const archive::Archive& a) {
  const int w = a.width(), h = a.height();
  if (w <= 0 || h <= 0) {
    return MakeError(ErrorCode::kInvalidArgument, "the archive has no pixels", "archive");
  }
  const imaging::ImageF* planes[] = {&a.normal_x, &a.normal_y, &a.coefficients[0],
                                     &a.coefficients[1], &a.coefficients[2], &a.confidence};
  const char* names[] = {"N.X", "N.Y", "S.0", "S.1", "S.2", "Q"};
  for (int i = 0; i < 6; ++i) {
    if (planes[i]->width() != w || planes[i]->height() != h || planes[i]->channels() != 1) {
      return MakeError(ErrorCode::kInvalidArgument,
                       "plane is " + std::to_string(planes[i]->width()) + "x" +
                           std::to_string(planes[i]->height()) + ", expected " +
                           std::to_string(w) + "x" + std::to_string(h) + " with 1 channel",
                       std::string("archive channel ") + names[i]);
    }
  }
  if (!std::isfinite(a.canvas_width_mm) || !std::isfinite(a.canvas_height_mm) ||
      a.canvas_width_mm < 0 || a.canvas_height_mm < 0) {
    return MakeError(ErrorCode::kOutOfRange, "canvas size must be finite and >= 0 mm",
                     "archive canvas_width_mm/canvas_height_mm");
  }
  Canvas c;
  c.width_ = w;
  c.height_ = h;
  // 0 = unknown: 1 pixel = 1 mm (archive.h).  One known side fixes the pitch of the other.
  c.width_mm_ = a.canvas_width_mm;
  c.height_mm_ = a.canvas_height_mm;
  if (c.width_mm_ == 0 && c.height_mm_ == 0) {
    c.width_mm_ = w;
    c.height_mm_ = h;
  } else if (c.width_mm_ == 0) {
    c.width_mm_ = c.height_mm_ * w / h;
  } else if (c.height_mm_ == 0) {
    c.height_mm_ = c.width_mm_ * h / w;
  }
  c.texels_.assign(static_cast<size_t>(w) * h * kStride, 0.0f);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const float nx = a.normal_x.at(x, y), ny = a.normal_y.at(x, y);
      const float s[3] = {a.coefficients[0].at(x, y), a.coefficients[1].at(x, y),
                          a.coefficients[2].at(x, y)};
      const float q = a.confidence.at(x, y);
      const bool finite = std::isfinite(nx) && std::isfinite(ny) && std::isfinite(s[0]) &&
                          std::isfinite(s[1]) && std::isfinite(s[2]) && std::isfinite(q);
      const float r2 = nx * nx + ny * ny;
      if (!finite || r2 > 1.0f + 1e-5f) {
        return MakeError(ErrorCode::kOutOfRange,
                         finite ? "|(N.X, N.Y)| > 1: not a unit normal" : "NaN or Inf",
                         "archive pixel (" + std::to_string(x) + ", " + std::to_string(y) + ")");
      }
      float* t = &c.texels_[(static_cast<size_t>(y) * w + x) * kStride];
      t[0] = nx;
      t[1] = ny;
      t[2] = std::sqrt(std::max(0.0f, 1.0f - r2));  // N.Z ≥ 0 (archive.h)
      t[3] = s[0];
      t[4] = s[1];
      t[5] = s[2];
      t[6] = q > 0.0f ? 1.0f : 0.0f;
    }
  }
  const double hw = c.width_mm_ / 2, hh = c.height_mm_ / 2;
  c.corners_mm_ = {Eigen::Vector3d(-hw, hh, 0), Eigen::Vector3d(hw, hh, 0),
                   Eigen::Vector3d(hw, -hh, 0), Eigen::Vector3d(-hw, -hh, 0)};
  const int tri[2][3] = {{0, 1, 2}, {0, 2, 3}};
  for (int k = 0; k < 2; ++k) {
    const Eigen::Vector3d& p0 = c.corners_mm_[static_cast<size_t>(tri[k][0])];
    const Eigen::Vector3d e1 = c.corners_mm_[static_cast<size_t>(tri[k][1])] - p0;
    const Eigen::Vector3d e2 = c.corners_mm_[static_cast<size_t>(tri[k][2])] - p0;
    const Eigen::Vector3d n = e1.cross(e2);
    c.plane_normal_ = n.normalized();
    // b1 = ((q × e2)·n) / ((e1 × e2)·n) = q·(e2 × n)/|n|², b2 = q·(n × e1)/|n|².
    c.triangles_[static_cast<size_t>(k)] = {p0, e2.cross(n) / n.squaredNorm(),
                                            n.cross(e1) / n.squaredNorm()};
  }
  return c;
}

bool Canvas::Intersect(const Ray& ray, Hit* hit) const {
  const double denom = plane_normal_.dot(ray.direction);
  if (std::abs(denom) < 1e-12) return false;  // parallel to the canvas
  const double t = plane_normal_.dot(triangles_[0].p0 - ray.origin_mm) / denom;
  if (!(t > 0.0)) return false;  // behind the ray's origin
  const Eigen::Vector3d p = ray.origin_mm + t * ray.direction;
  // A tiny tolerance so the shared diagonal and the outer edges never leave a crack.
  constexpr double kEdge = 1e-12;
  for (int k = 0; k < 2; ++k) {
    const TrianglePrecomp& tri = triangles_[static_cast<size_t>(k)];
    const Eigen::Vector3d q = p - tri.p0;
    const double b1 = tri.g1.dot(q), b2 = tri.g2.dot(q);
    if (b1 < -kEdge || b2 < -kEdge || b1 + b2 > 1.0 + kEdge) continue;
    // Texture coordinates from the vertices' (u, v): triangle 0 = (0,0),(1,0),(1,1);
    // triangle 1 = (0,0),(1,1),(0,1).
    hit->u = std::clamp(k == 0 ? b1 + b2 : b1, 0.0, 1.0);
    hit->v = std::clamp(k == 0 ? b2 : b1 + b2, 0.0, 1.0);
    hit->point_mm = p;
    return true;
  }
  return false;
}

bool Canvas::Sample(double u, double v, SurfaceSample* out) const {
  // Texel centres sit at (i + 0.5) / W; clamp to the edge texels outside them.
  const double fx = std::clamp(u * width_ - 0.5, 0.0, static_cast<double>(width_ - 1));
  const double fy = std::clamp(v * height_ - 0.5, 0.0, static_cast<double>(height_ - 1));
  const int x0 = static_cast<int>(fx), y0 = static_cast<int>(fy);
  const int x1 = std::min(x0 + 1, width_ - 1), y1 = std::min(y0 + 1, height_ - 1);
  const float ax = static_cast<float>(fx - x0), ay = static_cast<float>(fy - y0);
  const float* t00 = &texels_[(static_cast<size_t>(y0) * width_ + x0) * kStride];
  const float* t10 = &texels_[(static_cast<size_t>(y0) * width_ + x1) * kStride];
  const float* t01 = &texels_[(static_cast<size_t>(y1) * width_ + x0) * kStride];
  const float* t11 = &texels_[(static_cast<size_t>(y1) * width_ + x1) * kStride];
  // Weights times validity, so invalid texels (Q = 0) never bleed into valid ones.
  const float w00 = (1 - ax) * (1 - ay) * t00[6], w10 = ax * (1 - ay) * t10[6];
  const float w01 = (1 - ax) * ay * t01[6], w11 = ax * ay * t11[6];
  const float wsum = w00 + w10 + w01 + w11;
  if (!(wsum > 1e-6f)) return false;
  float r[6];
  for (int k = 0; k < 6; ++k) r[k] = w00 * t00[k] + w10 * t10[k] + w01 * t01[k] + w11 * t11[k];
  const float inv = 1.0f / wsum;
  Eigen::Vector3f n(r[0], r[1], r[2]);
  const float len = n.norm();
  // Opposite normals can cancel; such a texel neighbourhood has no meaningful normal.
  if (!(len > 1e-6f * wsum)) return false;
  out->normal = n / len;
  out->sigma = {r[3] * inv, r[4] * inv, r[5] * inv};
  return true;
}

}  // namespace impasto::render
