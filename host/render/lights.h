// Lights of a render (METHOD.md §6: "any viewpoint and lighting, ambient light and any SPD"):
// directional or point lamps, each with its own SPD and intensity, plus an ambient term.
//
// Intensity is relative illuminance: a lamp of intensity 1 lighting the perfect diffuser
// head-on gives Y = 1 (XYZ output) or (1, 1, 1) (camera output in white-board units).  A point
// lamp's intensity is that value at the canvas centre; elsewhere it falls off as 1/r².
#pragma once

#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "common/result.h"
#include "spectral/spectrum.h"

namespace impasto::render {

enum class LightKind { kDirectional, kPoint };

struct Light {
  LightKind kind = LightKind::kDirectional;
  Eigen::Vector3d direction{0.0, 0.0, 1.0};      // toward the lamp, unit (directional)
  Eigen::Vector3d position_mm{0.0, 0.0, 1000.0};  // canvas frame (point)
  spectral::Spectrum spd;
  std::string spd_name;
  double intensity = 1.0;
};

// Uniform ambient light from the hemisphere above the canvas: a Lambertian facet with normal
// n reflects (1 + n_z)/2 · S(λ)·A(λ) (the view factor of a tilted plane to the hemisphere;
// cast shadows and inter-reflection are not modelled, §6).
struct Ambient {
  spectral::Spectrum spd;
  std::string spd_name;
  double level = 0.0;  // same units as Light::intensity
};

struct Lighting {
  std::vector<Light> lights;
  Ambient ambient;
};

// Loads an SPD by illuminant name or CSV path (spectral::LoadIlluminant by default).
using SpdLoader = std::function<Result<spectral::Spectrum>(std::string_view)>;
SpdLoader DefaultSpdLoader();

// Checks an SPD for use as a lamp: finite, ≥ 0, not all zero.  `where` names it in errors.
Status ValidateSpd(const spectral::Spectrum& spd, const std::string& where);

// "az=45,el=30[,dist=800][,i=0.8][,spd=A]" (degrees; with dist a point lamp at that distance
// in mm) or "x=..,y=..,z=..[,i=..][,spd=..]" (mm, canvas frame).  A lamp at or below the
// canvas plane (el ≤ 0, z ≤ 0) is an error: it cannot light the painted side.
Result<Light> ParseLight(std::string_view spec, const spectral::Spectrum& default_spd,
                         const std::string& default_spd_name, const SpdLoader& loader);

// "SPD:level", e.g. "D65:0.1" (the SPD a name or a CSV path).
Result<Ambient> ParseAmbient(std::string_view spec, const SpdLoader& loader);

// Direction (toward the lamp) and relative irradiance factor of `light` at canvas point p.
inline void LightAt(const Light& light, const Eigen::Vector3d& p_mm, Eigen::Vector3d* l,
                    double* falloff) {
  if (light.kind == LightKind::kDirectional) {
    *l = light.direction;
    *falloff = light.intensity;
    return;
  }
  const Eigen::Vector3d d = light.position_mm - p_mm;
  const double r2 = d.squaredNorm();
  *l = d / std::sqrt(r2);
  // Inverse square, normalised so the centre of the canvas receives `intensity`.
  *falloff = light.intensity * light.position_mm.squaredNorm() / r2;
}

}  // namespace impasto::render
