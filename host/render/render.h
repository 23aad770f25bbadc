// Ray casting with one bounce (METHOD.md §6) through the reflection model of eq. (10):
//   Y(λ) = Σ_j I_j [cos θ_l S(λ) + β D F G / cos θ_v] E_j(λ) + a S(λ) A(λ),
//   S(λ) = Σ_k σ_k S_k(λ)  (eq. 5),  output_i = k_i Σ_λ Y(λ) c_i(λ) Δλ  (eq. 19 / eq. 1).
// Two paths compute it: the fast path uses linearity (per lamp a 3×3 from σ to the output
// and the lamp's own colour for the lobe, response.h); the spectral path sums 61 samples per
// pixel and lamp.  They must agree to 1e-5 relative (paths_test.cpp).
#pragma once

#include <array>
#include <string>

#include "archive/archive.h"
#include "common/result.h"
#include "imaging/image.h"
#include "render/lights.h"
#include "render/response.h"
#include "render/scene.h"
#include "render/view.h"

namespace impasto::render {

enum class RenderPath { kFast, kSpectral };

// The painting's material: the reflectance basis and the varnish lobe (archive.h).
struct Material {
  std::array<spectral::Spectrum, 3> basis;
  archive::SpecularLobe lobe;
};
Material MaterialFromArchive(const archive::Archive& archive);

struct RenderOptions {
  RenderPath path = RenderPath::kFast;
  int supersample = 1;  // N×N stratified samples per output pixel (1..8)
  int threads = 0;      // 0 = all cores
};

// A 3-channel float image in the response's units (XYZ with the white Y = 1 per unit of lamp
// intensity, or camera RGB in white-board units); 0 where no ray meets a valid canvas texel.
Result<imaging::ImageF> Render(const Canvas& canvas, const Material& material,
                               const Lighting& lighting, const Camera& camera,
                               const ResponseSet& response, const RenderOptions& options);

// Render into `image`, reusing its buffer when it already has the output's shape (w × h × 3):
// a sweep or a preview loop then never pays for a fresh 100 MB frame (allocation and zero
// fill alone take ~50 ms of one core at 3840×2160).  On error the image's content is
// unspecified.
Status RenderInto(const Canvas& canvas, const Material& material, const Lighting& lighting,
                  const Camera& camera, const ResponseSet& response, const RenderOptions& options,
                  imaging::ImageF* image);

// XYZ (or camera RGB) of the perfect diffuser at normal incidence under the whole lighting,
// the white that adaptation maps to the display white.
Eigen::Vector3d SceneWhite(const Lighting& lighting, const ResponseSet& response);

}  // namespace impasto::render
