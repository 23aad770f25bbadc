// `impasto render ARCHIVE -o OUT ...` — the painting under any lamp spectrum, light and
// viewpoint (METHOD.md §6; docs/renderer.md).  Thin: parse, call impasto_render, report.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <optional>
#include <string>
#include <vector>

#include "cli/command.h"
#include "render/render_command.h"

namespace impasto::cli {


void Register_render(CLI::App& app, CommandContext& ctx) {
  auto args = std::make_shared<render::RenderCommand>();
  auto* sub = app.add_subcommand(
      "render", "Render an archive under any lamp spectrum, lights and viewpoint (METHOD.md §6)");
  sub->add_option("archive", args->archive, "archive (.exr) written by `impasto reconstruct`")
      ->required();
  sub->add_option("-o,--out", args->out, "output image: .png, .tif, .exr (sweeps: numbered)")
      ->required();
  sub->add_option("--illuminant", args->illuminant,
                  "lamp SPD for lights without spd=: D65, A, FL11, LED-B3, ... or FILE.csv");
  sub->add_option("--light", args->lights,
                  "az=DEG,el=DEG[,dist=MM] or x=MM,y=MM,z=MM, with optional i=INTENSITY, "
                  "spd=NAME (repeatable; default az=135,el=45)");
  sub->add_option("--ambient", args->ambient, "ambient light SPD:level, e.g. D65:0.1");
  sub->add_option("--view", args->view, "ortho (default) or az=DEG,el=DEG[,dist=MM][,fov=DEG]");
  sub->add_option("--size", args->size, "output WxH (default: the archive's size)");
  sub->add_option("--space", args->space, "srgb | p3 | linear | xyz");
  sub->add_option("--adapt", args->adapt, "none (colorimetric, as the paper) | bradford | cat16");
  sub->add_option("--exposure", args->exposure_ev, "exposure in EV (output × 2^EV)");
  sub->add_option("--supersample", args->supersample, "N×N samples per pixel (1..8)");
  sub->add_option("--bits", args->bits, "PNG depth: 8 or 16");
  sub->add_option("--path", args->path, "fast (linear operators) | spectral (61 samples)");
  sub->add_option("--sweep", args->sweep, "light:N or view:N — N numbered frames");
  sub->add_option("--animate", args->animate, "with --sweep: also an animated .gif");
  sub->add_option("--threads", args->threads, "worker threads (0 = all cores)");
  sub->callback([args, &ctx] {
    std::string summary;
    const Status s = render::RunRenderCommand(*args, &summary);
    if (!s.ok()) {
      ReportError(ctx, "render", s.error());
      return;
    }
    std::printf("%s\n", summary.c_str());
    ctx.exit_code = 0;
  });
}

}  // namespace impasto::cli
