#include "render/colour_out.h"

#include <cmath>

#include "spectral/colour.h"

namespace impasto::render {

Result<OutputSpace> ParseOutputSpace(std::string_view name) {
  if (name == "srgb") return OutputSpace::kSrgb;
  if (name == "p3") return OutputSpace::kDisplayP3;
  if (name == "linear") return OutputSpace::kLinearRec709;
  if (name == "xyz") return OutputSpace::kXyz;
  return MakeError(ErrorCode::kInvalidArgument,
                   "unknown colour space '" + std::string(name) + "' (srgb, p3, linear, xyz)",
                   "--space");
}

Result<Adaptation> ParseAdaptation(std::string_view name) {
  if (name == "none") return Adaptation::kNone;
  if (name == "bradford") return Adaptation::kBradford;
  if (name == "cat16") return Adaptation::kCat16;
  return MakeError(ErrorCode::kInvalidArgument,
                   "unknown adaptation '" + std::string(name) + "' (none, bradford, cat16)",
                   "--adapt");
}

const char* OutputSpaceName(OutputSpace space) {
  switch (space) {
    case OutputSpace::kSrgb: return "sRGB";
    case OutputSpace::kDisplayP3: return "Display P3";
    case OutputSpace::kLinearRec709: return "linear Rec.709";
    case OutputSpace::kXyz: return "CIE XYZ";
  }
  return "?";
}

bool UsesSrgbTransfer(OutputSpace space) {
  return space == OutputSpace::kSrgb || space == OutputSpace::kDisplayP3;
}

Result<Eigen::Matrix3d> OutputMatrix(const ColourOptions& options,
                                     const Eigen::Vector3d& scene_white_xyz) {
  if (!std::isfinite(options.exposure_ev) || std::abs(options.exposure_ev) > 30.0) {
    return MakeError(ErrorCode::kOutOfRange, "exposure must be within ±30 EV", "--exposure");
  }
  Eigen::Matrix3d adapt = Eigen::Matrix3d::Identity();
  if (options.adaptation != Adaptation::kNone) {
    if (!scene_white_xyz.allFinite() || !(scene_white_xyz[1] > 0.0)) {
      return MakeError(ErrorCode::kInvalidArgument,
                       "the scene has no light to adapt from (white Y = 0)", "--adapt");
    }
    // Adapt the scene white, at its own luminance, to D65 at that luminance: the exposure
    // stays the user's, only the chromaticity moves.
    const Eigen::Vector3d d65 = spectral::WhiteD65() * (scene_white_xyz[1] / spectral::WhiteD65()[1]);
    adapt = spectral::AdaptationMatrix(scene_white_xyz, d65,
                                       options.adaptation == Adaptation::kBradford
                                           ? spectral::Cat::kBradford
                                           : spectral::Cat::kCat16);
  }
  Eigen::Matrix3d space = Eigen::Matrix3d::Identity();
  switch (options.space) {
    case OutputSpace::kSrgb:
    case OutputSpace::kLinearRec709:
      space = spectral::XyzToRgbMatrix(spectral::RgbSpace::kSrgb);
      break;
    case OutputSpace::kDisplayP3:
      space = spectral::XyzToRgbMatrix(spectral::RgbSpace::kDisplayP3);
      break;
    case OutputSpace::kXyz:
      break;
  }
  const Eigen::Matrix3d m = std::exp2(options.exposure_ev) * space * adapt;
  return m;
}

void ApplyMatrix(const Eigen::Matrix3d& m, imaging::ImageF* image) {
  const Eigen::Matrix3f mf = m.cast<float>();
  float* p = image->data();
  const size_t n = image->pixel_count();
  for (size_t i = 0; i < n; ++i, p += 3) {
    const Eigen::Vector3f v = mf * Eigen::Vector3f(p[0], p[1], p[2]);
    p[0] = v[0];
    p[1] = v[1];
    p[2] = v[2];
  }
}

}  // namespace impasto::render
