// The canvas as the renderer sees it (METHOD.md §6): a quad of two triangles in the plane
// z = 0 at the painting's physical size in mm, centred on the origin (x right, y up, z toward
// the camera: the frame of imaging::Lamp), carrying the archive's normals and basis
// coefficients, sampled bilinearly so the render resolution is independent of the archive's.
#pragma once

#include <algorithm>
#include <array>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "archive/archive.h"
#include "common/result.h"

namespace impasto::render {

struct Ray {
  Eigen::Vector3d origin_mm;
  Eigen::Vector3d direction;  // unit
};

// Where a ray meets the canvas: texture coordinates (u right, v down, both in [0, 1], the
// archive's column and row direction) and the point in mm.
struct Hit {
  double u = 0.0;
  double v = 0.0;
  Eigen::Vector3d point_mm = Eigen::Vector3d::Zero();
};

// What the archive says at one point: unit normal and the three basis coefficients σ_k.
struct SurfaceSample {
  Eigen::Vector3f normal{0.0f, 0.0f, 1.0f};
  std::array<float, 3> sigma{0.0f, 0.0f, 0.0f};
};

class Canvas {
 public:
  // Validates the archive's planes (same size, non-empty, finite, |(N.X, N.Y)| ≤ 1) and its
  // physical size (0 = unknown: 1 pixel = 1 mm, as archive.h documents).
  static Result<Canvas> FromArchive(const archive::Archive& archive);

  double width_mm() const { return width_mm_; }
  double height_mm() const { return height_mm_; }
  int width_px() const { return width_; }
  int height_px() const { return height_; }

  // Ray against the quad's two triangles: the ray meets their common plane, then the
  // barycentric coordinates decide which triangle holds the point (Badouel 1990).  Front or
  // back face alike; false when it misses.
  bool Intersect(const Ray& ray, Hit* hit) const;

  // Bilinear interpolation of the archive planes at (u, v), over the valid texels only
  // (confidence > 0), the normal renormalised.  false where no valid texel contributes.
  bool Sample(double u, double v, SurfaceSample* out) const;

  // Canvas point (mm) of texture coordinates (u, v).
  Eigen::Vector3d PointAt(double u, double v) const {
    return {(u - 0.5) * width_mm_, (0.5 - v) * height_mm_, 0.0};
  }

  // Row-at-a-time access for the renderer's orthographic fast path (render.cpp): the bilinear
  // taps of one axis, computed exactly as Sample does, so both give the same texel weights.
  struct AxisTaps {
    int i0 = 0, i1 = 0;
    float frac = 0.0f;  // weight of i1
  };
  AxisTaps TapsU(double u) const { return Taps(u, width_); }
  AxisTaps TapsV(double v) const { return Taps(v, height_); }
  // Texel (x, y): nx, ny, nz, σ0, σ1, σ2, valid (1/0), pad.
  static constexpr int kTexelFloats = 8;
  const float* texel(int x, int y) const {
    return &texels_[(static_cast<size_t>(y) * width_ + x) * kTexelFloats];
  }

 private:
  // One texel: nx, ny, nz, σ0, σ1, σ2, valid, pad — 32 bytes, so a bilinear tap pair is one
  // or two cache lines and the hot loop reads one array, not six planes.
  static constexpr int kStride = kTexelFloats;

  // Texel centres sit at (i + 0.5) / n; clamp to the edge texels outside them.
  static AxisTaps Taps(double t, int n) {
    const double f = std::clamp(t * n - 0.5, 0.0, static_cast<double>(n - 1));
    AxisTaps a;
    a.i0 = static_cast<int>(f);
    a.i1 = std::min(a.i0 + 1, n - 1);
    a.frac = static_cast<float>(f - a.i0);
    return a;
  }

  int width_ = 0;
  int height_ = 0;
  double width_mm_ = 0.0;
  double height_mm_ = 0.0;
  std::vector<float> texels_;
  // The quad's corners (mm): 0 = top-left (u=0,v=0), 1 = top-right, 2 = bottom-right,
  // 3 = bottom-left; triangles (0,1,2) and (0,2,3).
  std::array<Eigen::Vector3d, 4> corners_mm_;
  // Per triangle, for the plane-then-barycentrics test (Badouel 1990, "An efficient
  // ray-polygon intersection", Graphics Gems I): vertex 0, and the dual vectors g1, g2 with
  // b1 = g1·(P − p0), b2 = g2·(P − p0).  Both triangles share the plane normal.
  struct TrianglePrecomp {
    Eigen::Vector3d p0, g1, g2;
  };
  std::array<TrianglePrecomp, 2> triangles_;
  Eigen::Vector3d plane_normal_{0, 0, 1};
};

}  // namespace impasto::render
