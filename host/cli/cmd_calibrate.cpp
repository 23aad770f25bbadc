// `impasto calibrate lights|white|linearity|basis|bundle` — building a booth's calibration
// (docs/calibration.md).  Thin: parse, call impasto_calib (and the estimator for the basis),
// report what was measured.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "calib/bundle.h"
#include "calib/lights.h"
#include "calib/linearity.h"
#include "calib/lp_file.h"
#include "calib/white.h"
#include "cli/command.h"
#include "spectral/library.h"
#ifdef IMPASTO_CALIB_HAS_BASIS
#include "estimator/basis.h"
#include "estimator/basis_io.h"
#endif

namespace impasto::cli {
namespace {

namespace fs = std::filesystem;

struct LightsArgs {
  std::string images, out;
  double sphere_diameter_mm = 25.4, pixel_pitch_mm = 0.0, camera_distance_mm = 0.0;
  double sphere_base_z_mm = 0.0, white_level = 65535.0, min_ray_angle_deg = 3.0;
};

Status RunLights(const LightsArgs& a) {
  calib::LightsOptions opt;
  opt.camera.pixel_pitch_mm = a.pixel_pitch_mm;
  opt.camera.camera_distance_mm = a.camera_distance_mm;
  opt.sphere_diameter_mm = a.sphere_diameter_mm;
  opt.sphere_base_z_mm = a.sphere_base_z_mm;
  opt.min_ray_angle_deg = a.min_ray_angle_deg;
  IMPASTO_ASSIGN_OR_RETURN(auto frames, calib::ReadLightFrames(a.images, a.white_level, &opt.camera));
  if (!(opt.camera.pixel_pitch_mm > 0.0)) {  // a stack directory supplies it; loose images not
    return MakeError(ErrorCode::kInvalidArgument,
                     "the pixel pitch on the canvas is needed (" + a.images +
                         " holds no stack manifest to take it from)",
                     "--pixel-pitch-mm");
  }
  IMPASTO_ASSIGN_OR_RETURN(auto cal, calib::CalibrateLights(frames, opt));
  if (const fs::path parent = fs::path(a.out).parent_path(); !parent.empty()) {
    std::error_code ec;
    fs::create_directories(parent, ec);
    if (ec) return MakeError(ErrorCode::kIo, "cannot create the directory: " + ec.message(), parent.string());
  }
  IMPASTO_RETURN_IF_ERROR(calib::WriteLightsJson(cal, a.out));
  // The .lp beside it, one line per lamp, named by the lamp's first frame (as RTI tools
  // expect: the .lp lists the images of a capture).
  std::vector<calib::LpEntry> lp;
  for (const auto& l : cal.lamps) lp.push_back({l.samples.front().frame, l.direction});
  const fs::path lp_path = fs::path(a.out).replace_extension(".lp");
  IMPASTO_RETURN_IF_ERROR(calib::WriteLpFile(lp, lp_path));
  std::printf("%-10s %9s %9s  %-28s %s\n", "lamp", "elev_deg", "azim_deg", "position_mm",
              "rms_residual_mm / spheres");
  for (const auto& l : cal.lamps) {
    const double el = std::asin(std::clamp(l.direction.z(), -1.0, 1.0)) * 180.0 / M_PI;
    const double az = std::atan2(l.direction.y(), l.direction.x()) * 180.0 / M_PI;
    char pos[64] = "(distant)";
    if (l.position_mm) {
      std::snprintf(pos, sizeof pos, "%.1f %.1f %.1f", l.position_mm->x(), l.position_mm->y(),
                    l.position_mm->z());
    }
    std::printf("%-10s %9.2f %9.2f  %-28s %.2f / %zu%s%s\n", l.name.c_str(), el, az, pos,
                l.rms_residual_mm, l.samples.size(), l.note.empty() ? "" : "  ", l.note.c_str());
  }
  std::printf("wrote %s and %s\n", a.out.c_str(), lp_path.string().c_str());
  return OkStatus();
}

struct WhiteArgs {
  std::string frames, out, lights;
  double white_level = 65535.0, clip_sigma = 3.0;
};

Status RunWhite(const WhiteArgs& a) {
  std::optional<calib::FrameSet> dark;
  IMPASTO_ASSIGN_OR_RETURN(auto sets, calib::ReadFrameSets(a.frames, &dark));
  calib::WhiteOptions opt;
  opt.white_level = a.white_level;
  opt.clip_sigma = a.clip_sigma;
  std::vector<std::optional<Eigen::Vector3d>> positions;
  if (!a.lights.empty()) {
    IMPASTO_ASSIGN_OR_RETURN(auto lights, calib::ReadLightsJson(a.lights));
    opt.pixel_pitch_mm = lights.camera.pixel_pitch_mm;
    for (const auto& s : sets) {
      std::optional<Eigen::Vector3d> p;
      for (const auto& l : lights.lamps) {
        if (l.name == s.lamp) p = l.position_mm;
      }
      positions.push_back(p);
    }
  }
  IMPASTO_ASSIGN_OR_RETURN(auto cal, calib::CalibrateWhite(sets, dark, positions, opt));
  const fs::path out = a.out.empty() ? fs::path(a.frames) / "white_calibration" : fs::path(a.out);
  IMPASTO_RETURN_IF_ERROR(calib::WriteWhiteCalibration(cal, out));
  std::printf("%-10s %6s %9s %10s %10s %10s  %s\n", "lamp", "frames", "rejected", "R", "G", "B",
              "flags");
  for (const auto& l : cal.lamps) {
    std::string flags;
    for (const auto& f : l.flags) flags += (flags.empty() ? "" : "; ") + f;
    std::printf("%-10s %6d %9zu %10.1f %10.1f %10.1f  %s\n", l.lamp.c_str(), l.frames,
                l.rejected_samples, l.mean_rgb[0], l.mean_rgb[1], l.mean_rgb[2],
                flags.empty() ? "ok" : flags.c_str());
  }
  std::printf("dark: %s\nwrote %s\n", cal.dark ? "averaged and subtracted" : "none (no dark*.tif)",
              out.string().c_str());
  return OkStatus();
}

struct LinearityArgs {
  std::string series, out;
  double max_departure = 0.01;
};

Status RunLinearity(const LinearityArgs& a) {
  IMPASTO_ASSIGN_OR_RETURN(auto series, calib::ReadExposureSeries(a.series));
  calib::LinearityOptions opt;
  opt.max_departure = a.max_departure;
  IMPASTO_ASSIGN_OR_RETURN(auto res, calib::MeasureLinearity(std::move(series.frames), series.dark, opt));
  const fs::path out = a.out.empty() ? fs::path(a.series) / "linearity.json" : fs::path(a.out);
  IMPASTO_RETURN_IF_ERROR(calib::WriteLinearityJson(res, out));
  for (size_t c = 0; c < res.channels.size(); ++c) {
    const auto& ch = res.channels[c];
    std::printf("channel %zu: threshold %.0f%s, saturation %.0f, rms departure below %.3f %%\n", c,
                ch.threshold, ch.reached ? "" : " (not reached: the series never clips)",
                ch.saturation_level, 100.0 * ch.rms_departure);
  }
  std::printf("white_level (clipping threshold) %.0f, black level %.1f (%s), %d linear frames\n",
              res.white_level, res.black_level, res.black_source.c_str(), res.linear_frames);
  std::printf("wrote %s\n", out.string().c_str());
  return OkStatus();
}

struct BasisArgs {
  std::vector<std::string> sets;
  int k = 3;
  std::string out = "basis.csv";
};

Status RunBasis(const BasisArgs& a) {
#ifdef IMPASTO_CALIB_HAS_BASIS
  estimator::Basis basis;
  if (a.sets.empty()) {
    IMPASTO_ASSIGN_OR_RETURN(basis, estimator::DefaultBasis());
  } else {
    std::vector<spectral::SpectralTable> tables;
    for (const auto& s : a.sets) {
      IMPASTO_ASSIGN_OR_RETURN(auto t, spectral::LoadReflectanceSet(s));
      tables.push_back(std::move(t));
    }
    std::vector<const spectral::SpectralTable*> ptrs;
    for (const auto& t : tables) ptrs.push_back(&t);
    IMPASTO_ASSIGN_OR_RETURN(basis, estimator::BuildPcaBasis(ptrs, a.k));
  }
  IMPASTO_RETURN_IF_ERROR(estimator::WriteBasisCsv(basis, a.out));
  for (int k = 0; k < 3; ++k) {
    std::printf("S%d: %.4f %% of the variance\n", k, 100.0 * basis.variance_fraction[static_cast<size_t>(k)]);
  }
  std::printf("source: %s\nwrote %s\n", basis.source.c_str(), a.out.c_str());
  return OkStatus();
#else
  (void)a;
  return MakeError(ErrorCode::kUnsupported, "this build has no estimator library (basis PCA)");
#endif
}

struct BundleArgs {
  calib::BundleInputs in;
  std::string lights, white, linearity, basis, out;
  std::vector<std::string> lux;
};

Status RunBundle(BundleArgs a) {
  a.in.lights_json = a.lights;
  a.in.white_dir = a.white;
  a.in.linearity_json = a.linearity;
  a.in.basis_csv = a.basis;
  for (const auto& item : a.lux) {
    const size_t eq = item.find('=');
    char* end = nullptr;
    const double v = eq == std::string::npos ? 0.0 : std::strtod(item.c_str() + eq + 1, &end);
    if (eq == std::string::npos || end == item.c_str() + eq + 1 || *end != '\0' || !(v > 0.0)) {
      return MakeError(ErrorCode::kInvalidArgument, "expected LAMP=LUX with LUX > 0, got \"" + item + "\"", "--lux");
    }
    a.in.lux[item.substr(0, eq)] = v;
  }
  IMPASTO_ASSIGN_OR_RETURN(auto w, calib::WriteBundle(a.in, a.out));
  std::printf("calibration %s %s\n%s\n", w.version_id.c_str(),
              w.unchanged ? "(unchanged: same content as before)" : "(new version)",
              w.dir.string().c_str());
  return OkStatus();
}

void Finish(CommandContext& ctx, const Status& s) {
  if (!s.ok()) return ReportError(ctx, "calibrate", s.error());
  ctx.exit_code = 0;
}

}  // namespace

void Register_calibrate(CLI::App& app, CommandContext& ctx) {
  auto* cal = app.add_subcommand("calibrate", "Build the booth's calibration (docs/calibration.md)");
  cal->require_subcommand(1);

  auto la = std::make_shared<LightsArgs>();
  auto* lights = cal->add_subcommand("lights", "Light directions and lamp positions from mirror spheres");
  lights->add_option("--images", la->images, "directory of lamp frames (<lamp>.png, <lamp>@<k>.png)")->required();
  lights->add_option("--out", la->out, "light file (.json); the .lp is written beside it")->required();
  lights->add_option("--sphere-diameter-mm", la->sphere_diameter_mm, "mirror sphere diameter (default 25.4)");
  lights->add_option("--pixel-pitch-mm", la->pixel_pitch_mm, "size of a pixel on the canvas (a stack directory gives it)");
  lights->add_option("--camera-distance-mm", la->camera_distance_mm, "lens above the canvas (0 = orthographic)");
  lights->add_option("--sphere-base-z-mm", la->sphere_base_z_mm, "orthographic: height the spheres rest on");
  lights->add_option("--white-level", la->white_level, "code value of clipping (default 65535)");
  lights->add_option("--min-ray-angle-deg", la->min_ray_angle_deg, "fit positions only above this ray spread");
  lights->callback([la, &ctx] { Finish(ctx, RunLights(*la)); });

  auto wa = std::make_shared<WhiteArgs>();
  auto* white = cal->add_subcommand("white", "Flat-field: averaged white-board and dark frames, lamp checks");
  white->add_option("--frames", wa->frames, "directory: <lamp>@<k>.tif and dark@<k>.tif")->required();
  white->add_option("--out", wa->out, "output directory (default FRAMES/white_calibration)");
  white->add_option("--lights", wa->lights, "light file: enables the near-light falloff check");
  white->add_option("--white-level", wa->white_level, "clipping threshold (from calibrate linearity)");
  white->add_option("--clip-sigma", wa->clip_sigma, "outlier rejection in robust sigmas (default 3)");
  white->callback([wa, &ctx] { Finish(ctx, RunWhite(*wa)); });

  auto na = std::make_shared<LinearityArgs>();
  auto* lin = cal->add_subcommand("linearity", "Camera linearity and clipping threshold from an exposure series");
  lin->add_option("--series", na->series, "directory: series.csv or <name>_<ms>ms.tif, dark*.tif")->required();
  lin->add_option("--out", na->out, "linearity file (default SERIES/linearity.json)");
  lin->add_option("--max-departure", na->max_departure, "departure from linear that ends the range (0.01)");
  lin->callback([na, &ctx] { Finish(ctx, RunLinearity(*na)); });

  auto ba = std::make_shared<BasisArgs>();
  auto* basis = cal->add_subcommand("basis", "Reflectance basis: PCA without mean removal (estimator)");
  basis->add_option("--set", ba->sets, "reflectance set: FILE.csv or a name (repeatable; default: the booth's)");
  basis->add_option("--k", ba->k, "components (1..3, default 3)");
  basis->add_option("--out", ba->out, "basis CSV (default basis.csv)");
  basis->callback([ba, &ctx] { Finish(ctx, RunBasis(*ba)); });

  auto ua = std::make_shared<BundleArgs>();
  auto* bundle = cal->add_subcommand("bundle", "Assemble a versioned calibration bundle");
  bundle->add_option("--lights", ua->lights, "light file from calibrate lights")->required();
  bundle->add_option("--white", ua->white, "directory from calibrate white");
  bundle->add_option("--linearity", ua->linearity, "file from calibrate linearity");
  bundle->add_option("--camera", ua->in.camera, "camera sensitivities: name or CSV");
  bundle->add_option("--illuminant", ua->in.illuminant, "lamp SPD: name (A, D65, ...) or CSV");
  bundle->add_option("--basis", ua->basis, "basis CSV from calibrate basis");
  bundle->add_option("--lux", ua->lux, "LAMP=LUX measured at the canvas centre (repeatable)");
  bundle->add_option("--lux-per-code", ua->in.lux_per_code, "or: lux per board code value (booth constant)");
  bundle->add_option("--white-reflectance", ua->in.white_reflectance, "white board reflectance factor (default 1)");
  bundle->add_option("--out", ua->out, "bundle root (versions + current link)")->required();
  bundle->callback([ua, &ctx] { Finish(ctx, RunBundle(*ua)); });
}

}  // namespace impasto::cli
