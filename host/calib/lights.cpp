#include "calib/lights.h"

#include <algorithm>
#include <map>

#include <Eigen/Geometry>

namespace impasto::calib {

namespace {

// One sphere's observation: its centre from the outline, the highlight point as the first
// intersection of the highlight pixel's viewing ray with that sphere, the normal there, and
// the mirrored light direction l = 2 (n·v) n − v.
Result<SphereSample> Observe(const LightFrame& frame, int index, const SphereOutline& outline,
                             const Highlight& hl, const LightsOptions& opt) {
  const double radius_mm = 0.5 * opt.sphere_diameter_mm;
  SphereSample s;
  s.frame = frame.file;
  s.sphere_index = index;
  s.outline = outline;
  s.highlight_px = hl.centre_px;
  s.highlight_fitted = hl.fitted;
  s.centre_mm = SphereCentreFromOutline(opt.camera, outline, radius_mm, opt.sphere_base_z_mm);
  const Ray ray = PixelRay(opt.camera, hl.centre_px);
  auto hit = IntersectSphere(ray, s.centre_mm, radius_mm);
  if (!hit) {
    // The centroid can fall a hair outside the fitted outline only through a fitting error.
    return MakeError(ErrorCode::kNumerical,
                     "the highlight lies outside the fitted sphere outline",
                     frame.file + " (sphere " + std::to_string(index + 1) + ")");
  }
  s.surface_mm = *hit;
  const Eigen::Vector3d n = (s.surface_mm - s.centre_mm).normalized();
  s.direction = MirrorLightDirection(n, -ray.direction);
  if (!s.direction.allFinite() || s.direction.z() <= 0.0) {
    return MakeError(ErrorCode::kNumerical,
                     "the highlight implies a lamp below the canvas plane: the outline or the "
                     "camera model is wrong",
                     frame.file + " (sphere " + std::to_string(index + 1) + ")");
  }
  return s;
}

}  // namespace

Result<LightCalibration> CalibrateLights(const std::vector<LightFrame>& frames,
                                         const LightsOptions& opt) {
  IMPASTO_RETURN_IF_ERROR(ValidateCamera(opt.camera));
  if (!(opt.sphere_diameter_mm > 0.0)) {
    return MakeError(ErrorCode::kInvalidArgument, "sphere diameter must be positive",
                     "--sphere-diameter-mm");
  }
  if (frames.empty()) {
    return MakeError(ErrorCode::kNotFound, "no lamp frames to calibrate from");
  }
  LightCalibration cal;
  cal.camera = opt.camera;
  cal.sphere_diameter_mm = opt.sphere_diameter_mm;
  // Spheres per placement, found on the per-pixel maximum over the placement's frames.
  std::map<std::string, std::vector<SphereOutline>> outlines;
  std::map<std::string, imaging::ImageF> brightest;
  for (const LightFrame& f : frames) {
    if (f.luminance.width() != opt.camera.width_px || f.luminance.height() != opt.camera.height_px) {
      return MakeError(ErrorCode::kInvalidArgument,
                       "frame size differs from the camera's " +
                           std::to_string(opt.camera.width_px) + "x" +
                           std::to_string(opt.camera.height_px),
                       f.file);
    }
    auto [it, fresh] = brightest.try_emplace(f.placement, f.luminance);
    if (fresh) continue;
    for (size_t i = 0; i < f.luminance.sample_count(); ++i) {
      it->second.data()[i] = std::max(it->second.data()[i], f.luminance.data()[i]);
    }
  }
  for (const auto& [placement, im] : brightest) {
    // A failure here names the placement's first frame; with one frame, that frame.
    std::vector<std::string> files;
    for (const LightFrame& f : frames) {
      if (f.placement == placement) files.push_back(f.file);
    }
    const std::string where =
        files.size() == 1 ? files.front()
                          : "the brightest-of image of " + std::to_string(files.size()) +
                                " frames (" + files.front() + " ... " + files.back() + ")" +
                                (placement.empty() ? std::string() : " @" + placement);
    IMPASTO_ASSIGN_OR_RETURN(outlines[placement],
                             DetectSpheres(im, !opt.camera.orthographic(), opt.detect, where));
  }
  std::map<std::string, size_t> lamp_index;
  for (const LightFrame& f : frames) {
    const auto& spheres = outlines[f.placement];
    auto [it, inserted] = lamp_index.try_emplace(f.lamp, cal.lamps.size());
    if (inserted) {
      cal.lamps.push_back(LampCalibration{});
      cal.lamps.back().name = f.lamp;
    }
    LampCalibration& lamp = cal.lamps[it->second];
    for (size_t k = 0; k < spheres.size(); ++k) {
      const int idx = static_cast<int>(k);
      IMPASTO_ASSIGN_OR_RETURN(Highlight hl,
                               FindHighlight(f.luminance, spheres[k], opt.detect, f.file, idx,
                                             f.clip_luminance));
      IMPASTO_ASSIGN_OR_RETURN(SphereSample s, Observe(f, idx, spheres[k], hl, opt));
      lamp.samples.push_back(std::move(s));
    }
  }
  for (LampCalibration& lamp : cal.lamps) {
    std::vector<Ray> rays;
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (const SphereSample& s : lamp.samples) {
      rays.push_back(Ray{s.surface_mm, s.direction});
      mean += s.direction;
    }
    for (size_t i = 0; i < rays.size(); ++i) {
      for (size_t j = i + 1; j < rays.size(); ++j) {
        lamp.direction_spread_deg =
            std::max(lamp.direction_spread_deg, AngleDeg(rays[i].direction, rays[j].direction));
      }
    }
    lamp.direction = mean.normalized();
    if (rays.size() < 2) {
      lamp.note = "one sphere observation: direction only (distant-light model)";
      continue;
    }
    auto fit = IntersectRays(rays, opt.min_ray_angle_deg);
    if (!fit.ok()) {
      if (lamp.direction_spread_deg < opt.min_ray_angle_deg) {
        lamp.note = "rays nearly parallel: direction only (distant-light model)";
        continue;
      }
      Error e = fit.error();
      e.where = "lamp " + lamp.name;
      return e;
    }
    lamp.position_mm = fit->point_mm;
    lamp.rms_residual_mm = fit->rms_residual_mm;
    lamp.max_residual_mm = fit->max_residual_mm;
    lamp.direction = fit->point_mm.normalized();  // from the canvas centre (origin)
  }
  return cal;
}

}  // namespace impasto::calib
