// `impasto reconstruct` — run the estimator on a capture stack and write the archive.
//
//   impasto reconstruct STACK -o ARCHIVE.exr [--method none|paper|robust] [--lights 52,92,...]
//                       [--report report.json] [--no-specular] [--luminance]
//                       [--refine-specular] [--camera NAME] [--basis-set NAME] [--threads N]
//                       [--tile-error-deg D]
//
// STACK is a manifest directory (or manifest.json), a DiLiGenT object folder or an RTI .lp
// file/folder (imaging::ReadStack detects which).  The archive and the report are written
// atomically; the report says what was modelled and why (docs/estimator.md).
#include <CLI/CLI.hpp>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "archive/archive.h"
#include "calib/bundle.h"
#include "cli/command.h"
#include "common/atomic_file.h"
#include "estimator/estimator.h"
#include "imaging/stack_io.h"

namespace impasto::cli {
namespace {

struct ReconstructFlags {
  std::string stack;
  std::string out;
  std::string method = "robust";
  std::string lights;
  std::string report;
  bool no_specular = false;
  bool luminance = false;
  bool refine_specular = false;
  std::string camera;
  std::string basis_set;
  std::string calibration;
  int threads = 0;
  bool allow_invalid = false;
  std::optional<double> tile_error_deg;  // unset: the estimator's default
};

Result<estimator::Selection> ParseMethod(const std::string& m) {
  if (m == "none") return estimator::Selection::kNone;
  if (m == "paper") return estimator::Selection::kPaperRule;
  if (m == "robust") return estimator::Selection::kRobust;
  return MakeError(ErrorCode::kInvalidArgument, "unknown method '" + m + "' (none, paper, robust)", "--method");
}

Status RunReconstruct(const ReconstructFlags& f) {
  imaging::StackReadOptions ro;
  if (!f.lights.empty()) {
    IMPASTO_ASSIGN_OR_RETURN(ro.lights, imaging::ParseLightList(f.lights));
  }
  IMPASTO_ASSIGN_OR_RETURN(imaging::Stack stack, imaging::ReadStack(f.stack, ro));
  // A calibration bundle (impasto calibrate bundle) replaces what the stack says about its
  // lamps, white/dark frames, clipping level, camera and illuminant; the archive records
  // which version was used.
  std::string calibration_version;
  std::filesystem::path bundle_basis;  // the bundle's basis file, when it has one
  if (!f.calibration.empty()) {
    IMPASTO_ASSIGN_OR_RETURN(const calib::Bundle bundle, calib::LoadBundle(f.calibration));
    IMPASTO_RETURN_IF_ERROR(calib::ApplyBundle(bundle, &stack));
    calibration_version = bundle.version_id;
    bundle_basis = bundle.basis_csv;
  }
  estimator::EstimatorOptions opt;
  IMPASTO_ASSIGN_OR_RETURN(opt.selection, ParseMethod(f.method));
  opt.fit_specular = !f.no_specular;
  opt.use_luminance = f.luminance;
  opt.refine_normals_with_specular = f.refine_specular;
  opt.camera = f.camera;
  opt.basis_set = f.basis_set;
  // An explicit --basis-set overrides the bundle's basis; otherwise the bundle's is used.
  if (f.basis_set.empty() && !bundle_basis.empty()) opt.basis_csv = bundle_basis.string();
  opt.threads = f.threads;
  if (f.allow_invalid) opt.max_invalid_fraction = 1.0;
  if (f.tile_error_deg) opt.tile_direction_error_deg = *f.tile_error_deg;
  IMPASTO_ASSIGN_OR_RETURN(estimator::EstimateResult result, estimator::Estimate(stack, opt));
  // Said before anything is written, and kept in the report and the archive header.
  for (const std::string& a : result.assumptions) std::fprintf(stderr, "impasto reconstruct: assumed: %s\n", a.c_str());
  if (!calibration_version.empty()) result.archive.calibration_version = calibration_version;
  IMPASTO_RETURN_IF_ERROR(archive::WriteArchive(result.archive, f.out));
  if (!f.report.empty()) {
    IMPASTO_RETURN_IF_ERROR(WriteFileAtomically(f.report, result.report_json + "\n"));
  }
  // One line a person can read; the details are in the report.
  const auto j = nlohmann::json::parse(result.report_json, nullptr, false);
  double invalid = 0.0, kept = 0.0, ms = 0.0;
  if (!j.is_discarded()) {
    invalid = j["counts"].value("invalid_fraction", 0.0);
    kept = j["counts"].value("mean_kept", 0.0);
    ms = j["timings_ms"].value("total_ms", 0.0);
  }
  const auto& lobe = result.archive.specular;
  std::printf("%s: %dx%d, %zu lights, method %s: %.2f %% invalid, %.2f lights kept on average; %s; %.0f ms\n",
              f.out.c_str(), result.archive.width(), result.archive.height(), stack.frames.size(),
              f.method.c_str(), 100.0 * invalid, kept,
              lobe.present ? ("specular lobe gamma " + std::to_string(lobe.gamma_rad) + " rad, beta " +
                              std::to_string(lobe.beta)).c_str()
                           : ("no specular lobe (" + lobe.reason + ")").c_str(),
              ms);
  return OkStatus();
}

}  // namespace

void Register_reconstruct(CLI::App& app, CommandContext& ctx) {
  auto flags = std::make_shared<ReconstructFlags>();
  auto* sub = app.add_subcommand("reconstruct", "Estimate normals, reflectance and the varnish lobe from a stack");
  sub->add_option("stack", flags->stack, "Stack: manifest dir/json, DiLiGenT folder or RTI .lp")->required();
  sub->add_option("-o,--out", flags->out, "Archive to write (.exr)")->required();
  sub->add_option("--method", flags->method, "Selection: none, paper (§3.2) or robust (default)");
  sub->add_option("--lights", flags->lights, "1-based subset of the stack's lights, e.g. 52,92,80");
  sub->add_option("--report", flags->report, "Write the estimator's report (JSON) here");
  sub->add_flag("--allow-invalid", flags->allow_invalid,
                "Write the archive even when more than half of its pixels have no valid estimate");
  sub->add_flag("--no-specular", flags->no_specular, "Do not fit the varnish lobe (eqs 14-18)");
  sub->add_flag("--luminance", flags->luminance, "Photometric stereo on mean RGB instead of G");
  sub->add_flag("--refine-specular", flags->refine_specular,
                "Refine highlight pixels' normals with the fitted lobe explained");
  sub->add_option("--camera", flags->camera, "Camera sensitivities (name or CSV) overriding the stack's");
  sub->add_option("--basis-set", flags->basis_set, "Reflectance set for the PCA basis (default booth basis)");
  sub->add_option("--threads", flags->threads, "Worker threads (0 = all cores)");
  sub->add_option("--tile-error-deg", flags->tile_error_deg,
                  "Near lamps: bound on the lamp-direction error of a geometry tile, in (0, 1] deg "
                  "(default 0.2; docs/estimator.md, \"Near lamps: the tile bound\")");
  sub->add_option("--calibration", flags->calibration,
                  "Calibration bundle (a version directory, or a root whose 'current' is used)");
  sub->callback([flags, &ctx] {
    Status s = RunReconstruct(*flags);
    if (!s.ok()) ReportError(ctx, "reconstruct", s.error());
  });
}

}  // namespace impasto::cli
