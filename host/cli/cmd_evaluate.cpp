// `impasto evaluate` — an archive against ground truth, printed as JSON.
//
//   impasto evaluate ARCHIVE.exr --truth DIR_OR_Normal_gt.mat [--mask mask.png] [--stack STACK]
//                    [--normals N.tif --coefficients C.tif]
//
// Truth is a simulated stack (its directory or truth/: normals, per-pixel spectra, γ, β) or a
// DiLiGenT Normal_gt.mat (normals only; its mask.png beside it is used unless --mask says
// otherwise).  Reports whatever the truth allows: angular error (mean, median, p95 over
// pixels not flagged invalid, and the flagged fraction), spectral RMSE with the 3-basis
// floor, ΔE00 under the capture illuminant, D65, A and FL11, γ and β errors.
// --normals/--coefficients score another estimator's planes (the benchmark's numpy peer) with
// this same code: they replace the archive's per-pixel planes, the archive still supplies the
// basis and the capture illuminant.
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
  std::string normals;       // 3-channel float image: n_x, n_y, n_z (zero vector = invalid)
  std::string coefficients;  // 3-channel float image: σ_0..σ_2 on the archive's basis
};

nlohmann::json NormalJson(const estimator::NormalErrors& e) {
  return {{"pixels", e.pixels},          {"evaluated", e.evaluated}, {"flagged_fraction", e.flagged_fraction},
          {"mean_deg", e.mean_deg},      {"median_deg", e.median_deg}, {"p95_deg", e.p95_deg}};
}

// A plane file for --normals/--coefficients: float, the archive's size, 3 channels, finite.
Result<imaging::ImageF> ReadPlanes(const std::string& path, const archive::Archive& ar, const char* flag) {
  IMPASTO_ASSIGN_OR_RETURN(imaging::ImageF img, imaging::ReadImageF(path));
  if (img.width() != ar.width() || img.height() != ar.height() || img.channels() != 3) {
    return MakeError(ErrorCode::kInvalidArgument,
                     std::string(flag) + " is " + std::to_string(img.width()) + "x" + std::to_string(img.height()) +
                         "x" + std::to_string(img.channels()) + "; the archive is " + std::to_string(ar.width()) +
                         "x" + std::to_string(ar.height()) + " and 3 channels are needed",
                     path);
  }
  for (int y = 0; y < img.height(); ++y) {
    for (int x = 0; x < img.width(); ++x) {
      for (int c = 0; c < 3; ++c) {
        if (!std::isfinite(img.at(x, y, c))) {
          return MakeError(ErrorCode::kInvalidArgument,
                           std::string(flag) + ": not finite at pixel (" + std::to_string(x) + ", " +
                               std::to_string(y) + ") channel " + std::to_string(c),
                           path);
        }
      }
    }
  }
  return img;
}

// Puts the other estimator's planes in the archive: unit normals (x, y kept, z ≥ 0 implied as
// in the archive), confidence 1 where the normal is a unit vector with n_z ≥ 0, else 0
// (invalid, skipped by the metrics like the archive's own Q = 0 pixels).
Status ReplacePlanes(const EvaluateFlags& f, archive::Archive& ar) {
  IMPASTO_ASSIGN_OR_RETURN(imaging::ImageF n, ReadPlanes(f.normals, ar, "--normals"));
  IMPASTO_ASSIGN_OR_RETURN(imaging::ImageF s, ReadPlanes(f.coefficients, ar, "--coefficients"));
  for (int y = 0; y < ar.height(); ++y) {
    for (int x = 0; x < ar.width(); ++x) {
      const double nx = n.at(x, y, 0), ny = n.at(x, y, 1), nz = n.at(x, y, 2);
      const double len = std::sqrt(nx * nx + ny * ny + nz * nz);
      // 1e-3: float round-off of a normalised vector is ~1e-7; anything further is not unit.
      const bool valid = std::abs(len - 1.0) < 1e-3 && nz >= 0.0;
      ar.normal_x.at(x, y) = valid ? static_cast<float>(nx / len) : 0.0f;
      ar.normal_y.at(x, y) = valid ? static_cast<float>(ny / len) : 0.0f;
      ar.confidence.at(x, y) = valid ? 1.0f : 0.0f;
      for (int k = 0; k < 3; ++k) ar.coefficients[k].at(x, y) = valid ? s.at(x, y, k) : 0.0f;
    }
  }
  ar.specular.present = false;
  ar.specular.reason = "not evaluated: planes from --normals/--coefficients carry no lobe";
  return OkStatus();
}

Status RunEvaluate(const EvaluateFlags& f) {
  IMPASTO_ASSIGN_OR_RETURN(archive::Archive ar, archive::ReadArchive(f.archive));
  nlohmann::json out;
  out["archive"] = f.archive;
  out["truth"] = f.truth;
  if (f.normals.empty() != f.coefficients.empty()) {
    return MakeError(ErrorCode::kInvalidArgument, "--normals and --coefficients go together",
                     f.normals.empty() ? "--coefficients" : "--normals");
  }
  if (!f.normals.empty()) {
    IMPASTO_RETURN_IF_ERROR(ReplacePlanes(f, ar));
    out["planes"] = {{"normals", f.normals}, {"coefficients", f.coefficients}};
  }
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
                         {"mean_de00_a", se.mean_de00_a},
                         {"mean_de00_fl11", se.mean_de00_fl11},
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
  sub->add_option("--normals", flags->normals,
                  "Score these normals instead of the archive's (3-channel float image, x,y,z)");
  sub->add_option("--coefficients", flags->coefficients,
                  "Score these basis coefficients instead of the archive's (3-channel float image)");
  sub->callback([flags, &ctx] {
    Status s = RunEvaluate(*flags);
    if (!s.ok()) ReportError(ctx, "evaluate", s.error());
  });
}

}  // namespace impasto::cli
