// What a render needs from its scene before the first pixel (render.cpp): per lamp the
// fast path's operators M_j, e_j (response.h) and the spectral path's normalisation k_j,
// and the constants the vector row kernels (fast_ortho.h, fast_view.h) take, with the
// frame's output matrix folded in.  Internal to impasto_render.
#pragma once

#include <vector>

#include <Eigen/Core>

#include "render/fast_ortho.h"
#include "render/fast_render.h"
#include "render/fast_view.h"
#include "render/render.h"

namespace impasto::render::fast {

struct PreparedLight {
  const Light* light = nullptr;
  LampOperators ops;  // fast path: M_j and e_j (response.h)
  Eigen::Vector3d k;  // spectral path: per-channel normalisation k_i
  // A distant lamp seen by an orthographic camera: l, v and so q and θ_q are the same at
  // every pixel, and F(θ_q, n) is evaluated once.
  bool fixed_bisector = false;
  Eigen::Vector3d bisector = Eigen::Vector3d::UnitZ();
  double cos_theta_q = 1.0;
  double fresnel = 0.0;
};

struct Prepared {
  std::vector<PreparedLight> lights;
  LampOperators ambient_ops;  // fast path, scaled by the ambient level
  Eigen::Vector3d ambient_k = Eigen::Vector3d::Zero();
  const Ambient* ambient = nullptr;
  bool has_lobe = false;
  double gamma_rad = 0.0, beta = 0.0, index = 1.45;
};

Prepared Prepare(const Material& m, const Lighting& lighting, const ResponseSet& r,
                 const Camera& camera);

// Whether the orthographic kernel (an orthographic view, distant lamps) or the pinhole
// kernel (a pinhole view, distant lamps) computes the rows: fast path, one sample per pixel,
// and not forced per pixel by `output`.
bool OrthoKernelApplies(const Prepared& p, const Camera& camera, const RenderOptions& options,
                        const FrameOutput& output);
bool ViewKernelApplies(const Prepared& p, const Camera& camera, const RenderOptions& options,
                       const FrameOutput& output);

// The lamp constants of ShadeFast (render.cpp) with the output matrix P folded in:
// P (M σ) = (P M) σ by associativity (exact for P = I), so the kernels' sums come out in the
// frame's space.
OrthoShading MakeOrthoShading(const Prepared& p, const Eigen::Matrix3d& out);
ViewShading MakeViewShading(const Prepared& p, const Eigen::Matrix3d& out);

}  // namespace impasto::render::fast
