// `impasto evaluate` — an archive against ground truth, printed as JSON.
//
//   impasto evaluate ARCHIVE.exr --truth DIR_OR_Normal_gt.mat [--mask mask.png] [--stack STACK]
//
// Truth is a simulated stack (its directory or truth/: normals, per-pixel spectra, γ, β) or a
// DiLiGenT Normal_gt.mat (normals only; its mask.png beside it is used unless --mask says
// otherwise).  Reports whatever the truth allows: angular error (mean, median, p95 over
// pixels not flagged invalid, and the flagged fraction), spectral RMSE with the 3-basis
// floor, ΔE00 under D65 and the capture illuminant, γ and β errors.
#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "archive/archive.h"
#include "cli/command.h"
#include "estimator/evaluate.h"
#include "imaging/image_io.h"
#include "imaging/mat_v5.h"
#include "imaging/stack_io.h"
#include "sim/truth.h"

namespace impasto::cli {
namespace {

namespace fs = std::filesystem;

struct EvaluateFlags {
  std::string archive;
  std::string truth;
  std::string mask;
  std::string stack;
};

nlohmann::json NormalJson(const estimator::NormalErrors& e) {
  return {{"pixels", e.pixels},          {"evaluated", e.evaluated}, {"flagged_fraction", e.flagged_fraction},
          {"mean_deg", e.mean_deg},      {"median_deg", e.median_deg}, {"p95_deg", e.p95_deg}};
}

Status RunEvaluate(const EvaluateFlags& f) {
  IMPASTO_ASSIGN_OR_RETURN(archive::Archive ar, archive::ReadArchive(f.archive));
  nlohmann::json out;
  out["archive"] = f.archive;
  out["truth"] = f.truth;
  std::optional<imaging::ImageU16> mask;
  if (!f.mask.empty()) {
    IMPASTO_ASSIGN_OR_RETURN(mask, imaging::ReadImageU16(f.mask));
  } else if (!f.stack.empty()) {
    IMPASTO_ASSIGN_OR_RETURN(imaging::Stack stack, imaging::ReadStack(f.stack));
    mask = stack.mask;
  }
  const fs::path truth_path(f.truth);
  if (truth_path.extension() == ".mat") {
    IMPASTO_ASSIGN_OR_RETURN(imaging::ImageF normals, imaging::ReadDiligentNormals(truth_path));
    const fs::path beside = truth_path.parent_path() / "mask.png";
    if (!mask && fs::exists(beside)) {
      IMPASTO_ASSIGN_OR_RETURN(mask, imaging::ReadImageU16(beside));
      out["mask"] = beside.string();
    }
    IMPASTO_ASSIGN_OR_RETURN(estimator::NormalErrors ne,
                             estimator::CompareNormals(ar, normals, mask ? &*mask : nullptr));
    out["normals"] = NormalJson(ne);
    out["spectral"] = "not evaluated: DiLiGenT has no reflectance truth";
  } else {
    IMPASTO_ASSIGN_OR_RETURN(sim::Truth truth, sim::ReadTruth(truth_path));
    if (!truth.has_painting()) {
      return MakeError(ErrorCode::kInvalidArgument, "truth of scene '" + truth.scene + "' has no painting",
                       f.truth);
    }
    IMPASTO_ASSIGN_OR_RETURN(estimator::NormalErrors ne,
                             estimator::CompareNormals(ar, truth.normals, mask ? &*mask : nullptr));
    out["normals"] = NormalJson(ne);
    if (truth.regions.SameSize(ar.normal_x) && !truth.region_spectra.empty()) {
      const auto at = [&truth](int x, int y) -> const spectral::Spectrum* {
        const size_t r = truth.regions.at(x, y);
        return r < truth.region_spectra.size() ? &truth.region_spectra[r] : nullptr;
      };
      IMPASTO_ASSIGN_OR_RETURN(estimator::SpectralErrors se,
                               estimator::CompareSpectra(ar, at, ar.capture_illuminant_spd));
      out["spectral"] = {{"evaluated", se.evaluated},
                         {"mean_rmse", se.mean_rmse},
                         {"mean_projection_rmse", se.mean_projection_rmse},
                         {"rmse_over_projection", se.rmse_ratio},
                         {"mean_de00_capture", se.mean_de00_capture},
                         {"mean_de00_d65", se.mean_de00_d65},
                         {"capture_illuminant", ar.capture_illuminant}};
    }
    if (ar.specular.present && truth.gamma_rad > 0.0 && truth.beta > 0.0) {
      out["specular"] = {{"gamma_rad", ar.specular.gamma_rad},
                         {"gamma_truth_rad", truth.gamma_rad},
                         {"gamma_relative_error", (ar.specular.gamma_rad - truth.gamma_rad) / truth.gamma_rad},
                         {"beta", ar.specular.beta},
                         {"beta_truth", truth.beta},
                         {"beta_relative_error", (ar.specular.beta - truth.beta) / truth.beta}};
    } else {
      out["specular"] = {{"present", ar.specular.present}, {"reason", ar.specular.reason},
                         {"gamma_truth_rad", truth.gamma_rad}, {"beta_truth", truth.beta}};
    }
  }
  std::printf("%s\n", out.dump(2).c_str());
  return OkStatus();
}

}  // namespace

void Register_evaluate(CLI::App& app, CommandContext& ctx) {
  auto flags = std::make_shared<EvaluateFlags>();
  auto* sub = app.add_subcommand("evaluate", "Compare an archive with ground truth (JSON on stdout)");
  sub->add_option("archive", flags->archive, "Archive (.exr) written by reconstruct")->required();
  sub->add_option("--truth", flags->truth, "Simulated stack or truth/ dir, or DiLiGenT Normal_gt.mat")->required();
  sub->add_option("--mask", flags->mask, "Mask image (nonzero = evaluate)");
  sub->add_option("--stack", flags->stack, "Stack whose mask to use");
  sub->callback([flags, &ctx] {
    Status s = RunEvaluate(*flags);
    if (!s.ok()) ReportError(ctx, "evaluate", s.error());
  });
}

}  // namespace impasto::cli
