// `impasto export ARCHIVE ...` — what a conservator takes out of an archive besides renders:
// a normal map, the normals as float EXR, a diffuse-colour preview, and reflectance spectra.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <string>

#include "archive/archive.h"
#include "cli/command.h"
#include "imaging/image_io.h"
#include "render/exports.h"
#include "render/lights.h"
#include "render/render_io.h"
#include "spectral/library.h"

namespace impasto::cli {

namespace {

struct ExportArgs {
  std::string archive;
  std::string normal_map;
  std::string normals_exr;
  std::string preview;
  std::string illuminant = "D65";
  std::string space = "srgb";
  std::string spectrum;
  std::string region;
};

Status RunExport(const ExportArgs& a) {
  if (a.normal_map.empty() && a.normals_exr.empty() && a.preview.empty() && a.spectrum.empty()) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "nothing to export: give --normal-map, --normals-exr, --preview or "
                     "--spectrum",
                     "export");
  }
  if (!a.spectrum.empty() && a.region.empty()) {
    return MakeError(ErrorCode::kInvalidArgument, "--spectrum needs --at X,Y or X,Y,W,H", "--at");
  }
  // Validate every argument before the first file is written.
  render::ColourOptions colour;
  IMPASTO_ASSIGN_OR_RETURN(colour.space, render::ParseOutputSpace(a.space));
  spectral::Spectrum lamp;
  if (!a.preview.empty()) {
    IMPASTO_ASSIGN_OR_RETURN(lamp, spectral::LoadIlluminant(a.illuminant));
    IMPASTO_RETURN_IF_ERROR(render::ValidateSpd(lamp, "--illuminant " + a.illuminant));
  }
  render::PixelRect rect;
  if (!a.region.empty()) {
    IMPASTO_ASSIGN_OR_RETURN(rect, render::ParseRect(a.region));
  }
  IMPASTO_ASSIGN_OR_RETURN(const archive::Archive archive, archive::ReadArchive(a.archive));
  spectral::Spectrum reflectance;
  if (!a.spectrum.empty()) {
    IMPASTO_ASSIGN_OR_RETURN(reflectance, render::ReflectanceIn(archive, rect));
  }

  if (!a.normal_map.empty()) {
    render::WriteOptions w{render::OutputSpace::kLinearRec709, 16};  // data, no transfer
    IMPASTO_RETURN_IF_ERROR(render::WriteRender(render::NormalMapImage(archive), a.normal_map, w));
    std::printf("wrote %s (normal map, 16-bit, RGB = (n+1)/2)\n", a.normal_map.c_str());
  }
  if (!a.normals_exr.empty()) {
    IMPASTO_RETURN_IF_ERROR(imaging::WriteImage(render::NormalsImage(archive), a.normals_exr));
    std::printf("wrote %s (normals, float)\n", a.normals_exr.c_str());
  }
  if (!a.preview.empty()) {
    IMPASTO_ASSIGN_OR_RETURN(const spectral::Cmfs cmfs, spectral::LoadObserver());
    IMPASTO_ASSIGN_OR_RETURN(const imaging::ImageF img,
                             render::DiffusePreview(archive, lamp, cmfs, colour));
    IMPASTO_RETURN_IF_ERROR(render::WriteRender(img, a.preview, {colour.space, 8}));
    std::printf("wrote %s (diffuse colour under %s)\n", a.preview.c_str(), a.illuminant.c_str());
  }
  if (!a.spectrum.empty()) {
    const std::string comment = a.archive + " pixels x=" + std::to_string(rect.x) +
                                " y=" + std::to_string(rect.y) + " w=" +
                                std::to_string(rect.width) + " h=" + std::to_string(rect.height) +
                                ", basis: " + archive.basis_source;
    IMPASTO_RETURN_IF_ERROR(render::WriteSpectrumCsv(reflectance, comment, a.spectrum));
    std::printf("wrote %s (reflectance, 400-700 nm / 5 nm)\n", a.spectrum.c_str());
  }
  return OkStatus();
}

}  // namespace

void Register_export(CLI::App& app, CommandContext& ctx) {
  auto args = std::make_shared<ExportArgs>();
  auto* sub = app.add_subcommand("export", "Export normal maps, previews and spectra from an archive");
  sub->add_option("archive", args->archive, "archive (.exr)")->required();
  sub->add_option("--normal-map", args->normal_map, "16-bit PNG, RGB = (n+1)/2");
  sub->add_option("--normals-exr", args->normals_exr, "normals as 3-channel float EXR");
  sub->add_option("--preview", args->preview, "diffuse-colour preview (PNG/TIFF/EXR)");
  sub->add_option("--illuminant", args->illuminant, "illuminant for --preview (default D65)");
  sub->add_option("--space", args->space, "srgb | p3 | linear | xyz for --preview");
  sub->add_option("--spectrum", args->spectrum, "reflectance CSV at --at");
  sub->add_option("--at", args->region, "X,Y (one pixel) or X,Y,W,H (mean over a rectangle)");
  sub->callback([args, &ctx] {
    const Status s = RunExport(*args);
    if (!s.ok()) {
      ReportError(ctx, "export", s.error());
      return;
    }
    ctx.exit_code = 0;
  });
}

}  // namespace impasto::cli
