// ReportBuilder: see estimator_report.h.  Every decision the estimator takes about what to
// model is written here with its reason ("model only what the scene needs").
#include "estimator/estimator_report.h"

#include <cmath>

namespace impasto::estimator {

const char* SelectionName(Selection s) {
  switch (s) {
    case Selection::kNone: return "none";
    case Selection::kPaperRule: return "paper";
    case Selection::kRobust: return "robust";
  }
  return "?";
}

void ReportBuilder::SetSetup(const FlatFieldSetup& s, const imaging::Stack& stack) {
  auto& in = j_["input"];
  in["source"] = stack.source;
  in["format"] = stack.format;
  in["width"] = s.width;
  in["height"] = s.height;
  in["lights"] = s.lights;
  in["description"] = s.describe;
  in["saturation_code"] = s.saturation_code;
  in["noise_floor_codes"] = s.noise_floor_codes;
  auto& modelled = j_["modelled"];
  modelled["flat_field"] = s.whites.empty()
      ? "no white board: each frame divided by its lamp's rgb_intensity"
      : "white board under every lamp, eq. (6): I' = (I - D) / ((W - D) / cos theta_W) x rho_W";
  if (s.near_lights) {
    modelled["light_geometry"] = {
        {"model", "near point sources: direction (and 1/r^2 without a board) per tile from lamp "
                  "positions and pixel pitch"},
        {"tile_px", s.tile_px},
        {"max_direction_error_deg", s.tile_direction_error_deg}};
  } else {
    modelled["light_geometry"] = {{"model", "distant lamps: one direction per lamp"}};
  }
  // Ambient: the dark frame is the only witness.  Light in it is removed by the dark
  // subtraction of eq. (3) from frames and board alike, so no ambient term is fitted.
  if (s.dark) {
    const double range = stack.white_level - stack.black_level;
    const bool ambient = s.dark_mean_above_black_codes > 2.0 * s.read_noise_codes + 1e-3 * range;
    modelled["ambient"] = {
        {"dark_frame", true},
        {"dark_mean_above_black_codes", s.dark_mean_above_black_codes},
        {"read_noise_codes", s.read_noise_codes},
        {"detected", ambient},
        {"model", ambient ? "ambient light seen in the dark frame: removed by dark subtraction (eq. 3); "
                            "no ambient term fitted because it is constant across lamps"
                          : "dark frame at the black level: no ambient light, none modelled"}};
  } else {
    modelled["ambient"] = {{"dark_frame", false},
                           {"detected", false},
                           {"model", "no dark frame: black level subtracted; ambient cannot be seen, none modelled"}};
  }
}

void ReportBuilder::SetCounts(const PassCounts& c, const SelectionParams& p) {
  auto& sel = j_["selection"];
  sel["method"] = SelectionName(p.selection);
  sel["w1"] = p.w1;
  sel["w2"] = p.w2;
  sel["apply_w1"] = p.apply_w1;
  sel["residual_rejection"] = p.residual_rejection;
  sel["enforce_min_kept"] = p.enforce_min_kept;
  sel["min_kept"] = p.min_kept;
  sel["max_sqrt_cond"] = p.max_sqrt_cond;
  sel["outlier_fraction"] = p.outlier_fraction;
  sel["highlight_fraction"] = p.highlight_fraction;
  sel["intensity"] = p.use_luminance ? "luminance (mean of R, G, B)" : "G channel (paper)";
  sel["reflectance_average"] = p.paper_average ? "mean of I'/cos theta (eq. 6 as published)"
                                               : "least squares of I' = rho' cos theta";
  auto& k = j_["counts"];
  k["pixels"] = c.pixels;
  k["invalid"] = c.invalid;
  k["invalid_fraction"] = c.pixels > 0 ? static_cast<double>(c.invalid) / c.pixels : 0.0;
  k["with_saturated_sample"] = c.saturated;
  k["with_shadow_sample"] = c.shadowed;
  k["with_highlight_dropped"] = c.highlight;
  k["bounded_reflectance"] = c.bounded_reflectance;
  // The vectorised paths' shares (fast_pass.h): pixels finished with every light kept, and
  // pixels whose dropped lights the vectorised selection (fast_select.cpp) chose.
  k["fast_path"] = c.fast_path;
  k["fast_selection"] = c.fast_selection;
  k["mean_kept"] = c.pixels > 0 ? c.kept_sum / c.pixels : 0.0;
}

void ReportBuilder::SetSpecular(const SpecularFitResult& fit, int64_t candidates, int stride) {
  auto& s = j_["specular"];
  s["present"] = fit.lobe.present;
  s["reason"] = fit.lobe.reason;
  s["gamma_rad"] = fit.lobe.gamma_rad;
  s["beta"] = fit.lobe.beta;
  s["refractive_index"] = fit.lobe.refractive_index;
  s["candidates"] = candidates;
  s["samples_used"] = fit.samples_used;
  s["rms_residual"] = fit.rms_residual;
  s["grid_stride_px"] = stride;
  j_["modelled"]["specular"] = fit.lobe.present ? "Torrance-Sparrow lobe fitted (eqs 14-18): " + fit.lobe.reason
                                                : "no specular lobe: " + fit.lobe.reason;
}

void ReportBuilder::SetSpecularSkipped(const std::string& reason) {
  j_["specular"] = {{"present", false}, {"reason", reason}};
  j_["modelled"]["specular"] = "no specular lobe: " + reason;
}

void ReportBuilder::SetRefinement(const RefineCounts& c) {
  j_["refinement"] = {{"applied", true},
                      {"candidates", c.candidates},
                      {"refined", c.refined},
                      {"mean_change_deg", c.mean_change_deg}};
}

void ReportBuilder::SetRefinementSkipped(const std::string& reason) {
  j_["refinement"] = {{"applied", false}, {"reason", reason}};
}

void ReportBuilder::SetModel(const ReflectanceModel& m, const std::string& camera, const std::string& note,
                             const std::string& illuminant, const std::string& basis_source) {
  auto& r = j_["reflectance"];
  r["camera"] = camera;
  r["camera_source"] = note;
  r["illuminant"] = illuminant;
  r["basis"] = basis_source;
  r["h_condition_number"] = std::isfinite(m.condition_number()) ? m.condition_number() : -1.0;
  r["regularised"] = m.regularised();
}

void ReportBuilder::SetOptions(const EstimatorOptions& o) {
  j_["options"] = {{"selection", SelectionName(o.selection)},
                   {"use_luminance", o.use_luminance},
                   {"fit_specular", o.fit_specular},
                   {"refine_normals_with_specular", o.refine_normals_with_specular},
                   {"basis_set", o.basis_set},
                   {"camera", o.camera},
                   {"threads", o.threads}};
}

}  // namespace impasto::estimator
