// Estimate(): the whole estimator, METHOD.md §3-§5 in order — flat-field (3, 6), selection
// (§3.2), normals (4), reflectance (6-9), the specular lobe (14-18) — then the archive and a
// report of what was modelled and why.
#include "estimator/estimator.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <limits>
#include <cmath>
#include <string>
#include <vector>

#include "common/elapsed.h"
#include "estimator/basis.h"
#include "estimator/basis_io.h"
#include "estimator/estimator_report.h"

#include <Eigen/SVD>
#include "estimator/photometric.h"
#include "estimator/reflectance.h"
#include "estimator/refine.h"
#include "estimator/specular.h"
#include "spectral/library.h"

namespace impasto::estimator {

namespace {

using Clock = SteadyClock;

Status ValidateOptions(const EstimatorOptions& o) {
  if (!(o.w1 > 0.0 && std::isfinite(o.w1))) return MakeError(ErrorCode::kInvalidArgument, "must be > 0", "options.w1");
  if (!(o.w2 >= 0.0 && o.w2 < o.w1)) return MakeError(ErrorCode::kInvalidArgument, "must be in [0, w1)", "options.w2");
  if (o.min_kept < 3) return MakeError(ErrorCode::kInvalidArgument, "must be ≥ 3 (a normal has 3 unknowns)", "options.min_kept");
  if (!(o.max_sqrt_cond > 1.0)) return MakeError(ErrorCode::kInvalidArgument, "must be > 1", "options.max_sqrt_cond");
  if (!(o.outlier_fraction > 0.0)) return MakeError(ErrorCode::kInvalidArgument, "must be > 0", "options.outlier_fraction");
  if (!(o.highlight_fraction > 0.0)) return MakeError(ErrorCode::kInvalidArgument, "must be > 0", "options.highlight_fraction");
  if (!(o.saturation_fraction > 0.0 && o.saturation_fraction <= 1.0))
    return MakeError(ErrorCode::kInvalidArgument, "must be in (0, 1]", "options.saturation_fraction");
  if (!(o.tile_direction_error_deg > 0.0 && o.tile_direction_error_deg <= 1.0))
    return MakeError(ErrorCode::kInvalidArgument, "must be in (0, 1] degrees", "options.tile_direction_error_deg");
  if (o.specular_max_pixels < 1024) return MakeError(ErrorCode::kInvalidArgument, "must be ≥ 1024", "options.specular_max_pixels");
  return OkStatus();
}

Eigen::Vector3d BoundedSolve(const void* model, const Eigen::Vector3d& rho) {
  return static_cast<const ReflectanceModel*>(model)->Solve(rho);
}

}  // namespace

double LightSetCondition(const imaging::Stack& stack) {
  const int n = static_cast<int>(stack.frames.size());
  if (n < 3) return std::numeric_limits<double>::infinity();
  Eigen::MatrixXd l(n, 3);
  for (int i = 0; i < n; ++i) l.row(i) = stack.frames[static_cast<size_t>(i)].lamp.direction.normalized();
  const Eigen::Vector3d sv = Eigen::JacobiSVD<Eigen::MatrixXd>(l).singularValues();
  // Relative to the largest: below double precision's reach the set is rank-deficient.
  return sv(2) > 1e-12 * sv(0) ? sv(0) / sv(2) : std::numeric_limits<double>::infinity();
}

Status CheckLightGeometry(const imaging::Stack& stack) {
  const int n = static_cast<int>(stack.frames.size());
  if (n < 3) {
    return MakeError(ErrorCode::kInvalidArgument,
                     std::to_string(n) + " lamp(s): a surface normal has three unknowns, so at "
                         "least 3 lamps in different directions are needed",
                     "lamp directions");
  }
  const double cond = LightSetCondition(stack);
  if (!(cond <= kMaxLightSetCond)) {
    char buf[96];
    std::snprintf(buf, sizeof buf, "%.3g", cond);
    return MakeError(ErrorCode::kInvalidArgument,
                     "the " + std::to_string(n) + " lamp directions span too little for "
                         "photometric stereo: condition number " + buf + " (limit " +
                         std::to_string(static_cast<int>(kMaxLightSetCond)) +
                         "); they need three directions well apart, not all in one plane "
                         "through the surface point (or all the same)",
                     "lamp directions");
  }
  return OkStatus();
}

Result<EstimateResult> Estimate(const imaging::Stack& stack, const EstimatorOptions& options) {
  const auto t_start = Clock::now();
  IMPASTO_RETURN_IF_ERROR(ValidateOptions(options));
  IMPASTO_RETURN_IF_ERROR(CheckLightGeometry(stack));
  std::vector<std::string> assumptions;
  IMPASTO_ASSIGN_OR_RETURN(FlatFieldSetup setup, FlatFieldSetup::Create(stack, options));
  ReportBuilder report;
  report.SetSetup(setup, stack);

  // The spectral side: camera R_i, lamp E and the basis S_k give H (eq. 7).
  const auto t_model = Clock::now();
  spectral::CameraSensitivities camera;
  std::string camera_note;
  if (!options.camera.empty()) {
    IMPASTO_ASSIGN_OR_RETURN(camera, spectral::LoadCamera(options.camera));
    camera_note = "from the options";
  } else if (stack.camera) {
    camera = *stack.camera;
    camera_note = "from the stack";
  } else {
    IMPASTO_ASSIGN_OR_RETURN(camera, spectral::LoadCamera(spectral::kDefaultCamera));
    camera_note = "assumed (the stack names none)";
    assumptions.push_back("camera: " + std::string(spectral::kDefaultCamera) +
                          " assumed (the stack names none); pass --camera or add \"camera\" to the manifest");
  }
  spectral::Spectrum illuminant;
  std::string illuminant_name = stack.illuminant_name;
  if (stack.illuminant) {
    illuminant = *stack.illuminant;
    if (illuminant_name.empty()) illuminant_name = "stack SPD";
  } else {
    IMPASTO_ASSIGN_OR_RETURN(illuminant, spectral::LoadIlluminant("A"));
    illuminant_name = "A (assumed: the stack has no lamp SPD)";
    assumptions.push_back("lamp spectrum: CIE illuminant A assumed (the stack has no lamp SPD)");
  }
  Basis basis;
  if (!options.basis_csv.empty()) {
    IMPASTO_ASSIGN_OR_RETURN(basis, LoadBasisCsv(options.basis_csv));
  } else if (options.basis_set.empty()) {
    IMPASTO_ASSIGN_OR_RETURN(basis, DefaultBasis());
  } else {
    IMPASTO_ASSIGN_OR_RETURN(spectral::SpectralTable set, spectral::LoadReflectanceSet(options.basis_set));
    IMPASTO_ASSIGN_OR_RETURN(basis, BuildPcaBasis({&set}, 3));
  }
  IMPASTO_ASSIGN_OR_RETURN(ReflectanceModel model, ReflectanceModel::Create(camera, illuminant, basis));
  ReflectanceStep refl;
  refl.solve = model.SolveMatrix().cast<float>();
  refl.h = model.H().cast<float>();
  // The bound check runs on all 61 samples with Solve's own bounds (see ReflectanceStep).
  refl.check_lo = static_cast<float>(-model.bound_tolerance());
  refl.check_hi = static_cast<float>(model.max_reflectance() + model.bound_tolerance());
  for (int i = 0; i < spectral::kNumSamples; ++i) {
    refl.check_rows.emplace_back(static_cast<float>(basis.functions[0][i]),
                                 static_cast<float>(basis.functions[1][i]),
                                 static_cast<float>(basis.functions[2][i]));
  }
  if (!refl.check_rows.empty()) {
    refl.check_row_max = refl.check_row_min = refl.check_rows.front();
    for (const auto& row : refl.check_rows) {
      refl.check_row_max = refl.check_row_max.cwiseMax(row);
      refl.check_row_min = refl.check_row_min.cwiseMin(row);
    }
  }
  refl.model = &model;
  refl.bounded = &BoundedSolve;
  report.AddTiming("model_ms", MsSince(t_model));

  // Outputs: the archive planes and the quality planes, nothing else at full size.
  const int w = setup.width;
  const int h = setup.height;
  EstimateResult result;
  auto& ar = result.archive;
  ar.normal_x = imaging::ImageF(w, h, 1);
  ar.normal_y = imaging::ImageF(w, h, 1);
  for (auto& c : ar.coefficients) c = imaging::ImageF(w, h, 1);
  ar.confidence = imaging::ImageF(w, h, 1);
  result.quality.kept_count = imaging::Image<uint8_t>(w, h, 1);
  result.quality.sqrt_cond = imaging::ImageF(w, h, 1);
  result.quality.flags = imaging::Image<uint8_t>(w, h, 1);

  // The lobe is global (γ, β constant over the painting, §5.2): a grid of at most
  // specular_max_pixels samples it, so a 24 MP stack needs no full-size normal image.
  const double pixels = static_cast<double>(w) * h;
  const int stride = std::max(1, static_cast<int>(std::ceil(std::sqrt(pixels / options.specular_max_pixels))));
  // Allocated only when the lobe is fitted: nothing but the outputs at (near) full size.
  imaging::ImageF spec_normals;
  if (options.fit_specular) spec_normals = imaging::ImageF((w + stride - 1) / stride, (h + stride - 1) / stride, 3);
  std::vector<SpecularCandidate> candidates;
  PassOutputs out;
  out.archive = &ar;
  out.quality = &result.quality;
  if (options.fit_specular) {
    out.specular_normals = &spec_normals;
    out.specular_stride = stride;
    out.candidates = &candidates;
  }
  const SelectionParams params = ResolveSelection(options);
  const auto t_pass = Clock::now();
  IMPASTO_ASSIGN_OR_RETURN(PassCounts counts, RunPhotometricPass(setup, params, refl, options.threads, out));
  report.AddTiming("photometric_pass_ms", MsSince(t_pass));
  report.SetCounts(counts, params);

  // The varnish lobe, eqs (14)-(18).
  archive::SpecularLobe lobe;
  lobe.refractive_index = 1.45;
  if (options.fit_specular) {
    const auto t_spec = Clock::now();
    SpecularFitInput in;
    in.normals = &spec_normals;
    for (const auto& d : setup.centre_directions) in.light_directions.push_back(d.cast<double>());
    in.candidates = std::move(candidates);
    in.refractive_index = lobe.refractive_index;
    IMPASTO_ASSIGN_OR_RETURN(SpecularFitResult fit, FitSpecularLobe(in));
    lobe = fit.lobe;
    report.SetSpecular(fit, static_cast<int64_t>(in.candidates.size()), stride);
    report.AddTiming("specular_fit_ms", MsSince(t_spec));
  } else {
    lobe.present = false;
    lobe.reason = "not fitted: disabled by the caller (--no-specular)";
    report.SetSpecularSkipped(lobe.reason);
  }

  if (options.refine_normals_with_specular && lobe.present) {
    const auto t_ref = Clock::now();
    IMPASTO_ASSIGN_OR_RETURN(RefineCounts rc, RefineWithSpecular(setup, params, refl, lobe, options.threads, ar, result.quality));
    report.SetRefinement(rc);
    report.AddTiming("specular_refine_ms", MsSince(t_ref));
  } else if (options.refine_normals_with_specular) {
    report.SetRefinementSkipped("no specular lobe to explain highlights with");
  }

  ar.specular = lobe;
  ar.basis = basis.functions;
  ar.basis_source = basis.source;
  ar.camera = camera.name + " (" + camera_note + ")";
  ar.capture_illuminant = illuminant_name;
  ar.capture_illuminant_spd = illuminant;
  ar.canvas_width_mm = stack.canvas_width_mm > 0.0 ? stack.canvas_width_mm : setup.pixel_pitch_mm * w;
  ar.canvas_height_mm = stack.canvas_height_mm > 0.0 ? stack.canvas_height_mm : setup.pixel_pitch_mm * h;
  report.SetModel(model, camera.name, camera_note, illuminant_name, basis.source);
  report.SetOptions(options);
  if (!setup.near_lights && std::any_of(stack.frames.begin(), stack.frames.end(),
                                        [](const imaging::Frame& f) { return f.lamp.position_mm.has_value(); })) {
    assumptions.push_back("lamps treated as distant: the stack gives lamp positions but no pixel pitch, "
                          "so no pixel can be placed relative to them");
  }
  report.SetAssumptions(assumptions);
  report.AddTiming("total_ms", MsSince(t_start));
  // A mostly invalid result is not an archive anyone asked for (the stack, its lamps or its
  // white frames are wrong): an error, unless the caller allows it.
  const double invalid_fraction = counts.pixels > 0 ? static_cast<double>(counts.invalid) / counts.pixels : 0.0;
  if (invalid_fraction > options.max_invalid_fraction) {
    char buf[160];
    std::snprintf(buf, sizeof buf, "%.1f %% of the pixels have no valid estimate (limit %.0f %%)",
                  100.0 * invalid_fraction, 100.0 * options.max_invalid_fraction);
    return MakeError(ErrorCode::kNumerical,
                     std::string(buf) + ": check the frames, the lamp directions and the white frames "
                         "(or allow it: --allow-invalid)",
                     "estimate");
  }
  result.assumptions = assumptions;
  result.report_json = report.Json();
  ar.estimator_json = result.report_json;
  return result;
}

}  // namespace impasto::estimator
