#include "render/render_command.h"

#include <optional>

#include "archive/archive.h"
#include "render/sweep.h"
#include "spectral/library.h"

namespace impasto::render {

Status RunRenderCommand(const RenderCommand& a, std::string* summary) {
  if (a.out.empty()) return MakeError(ErrorCode::kInvalidArgument, "no output path", "-o");
  IMPASTO_RETURN_IF_ERROR(ValidateRenderPath(a.out));
  const SpdLoader loader = DefaultSpdLoader();
  IMPASTO_ASSIGN_OR_RETURN(const spectral::Spectrum lamp_spd, loader(a.illuminant));
  IMPASTO_RETURN_IF_ERROR(ValidateSpd(lamp_spd, "--illuminant " + a.illuminant));
  DisplayRequest req;
  const std::vector<std::string> light_specs =
      a.lights.empty() ? std::vector<std::string>{"az=135,el=45"} : a.lights;
  for (const std::string& spec : light_specs) {
    IMPASTO_ASSIGN_OR_RETURN(Light light, ParseLight(spec, lamp_spd, a.illuminant, loader));
    req.lighting.lights.push_back(std::move(light));
  }
  if (!a.ambient.empty()) {
    IMPASTO_ASSIGN_OR_RETURN(req.lighting.ambient, ParseAmbient(a.ambient, loader));
  }
  IMPASTO_ASSIGN_OR_RETURN(req.view, ParseView(a.view));
  if (!a.size.empty()) {
    IMPASTO_ASSIGN_OR_RETURN(const Eigen::Vector2i wh, ParseSize(a.size));
    req.width_px = wh.x();
    req.height_px = wh.y();
  }
  IMPASTO_ASSIGN_OR_RETURN(req.colour.space, ParseOutputSpace(a.space));
  IMPASTO_ASSIGN_OR_RETURN(req.colour.adaptation, ParseAdaptation(a.adapt));
  req.colour.exposure_ev = a.exposure_ev;
  req.render.supersample = a.supersample;
  req.render.threads = a.threads;
  if (a.path == "spectral") {
    req.render.path = RenderPath::kSpectral;
  } else if (a.path != "fast") {
    return MakeError(ErrorCode::kInvalidArgument, "path must be fast or spectral", "--path");
  }
  WriteOptions write;
  write.space = req.colour.space;
  write.png_bits = a.bits;
  if (a.bits != 8 && a.bits != 16) {
    return MakeError(ErrorCode::kInvalidArgument, "bits must be 8 or 16", "--bits");
  }
  std::optional<Sweep> sweep;
  if (!a.sweep.empty()) {
    IMPASTO_ASSIGN_OR_RETURN(sweep, ParseSweep(a.sweep));
  }
  if (!a.animate.empty() && !sweep) {
    return MakeError(ErrorCode::kInvalidArgument, "--animate needs --sweep", "--animate");
  }
  IMPASTO_ASSIGN_OR_RETURN(const spectral::Cmfs cmfs, spectral::LoadObserver());
  IMPASTO_ASSIGN_OR_RETURN(const archive::Archive archive, archive::ReadArchive(a.archive));
  if (sweep) {
    std::optional<std::filesystem::path> anim;
    if (!a.animate.empty()) anim = a.animate;
    IMPASTO_RETURN_IF_ERROR(WriteSweep(archive, cmfs, req, *sweep, a.out, write, anim));
    if (summary) {
      *summary = "wrote " + std::to_string(sweep->frames) + " frames " +
                 FramePath(a.out, 0).string() + " ...";
    }
    return OkStatus();
  }
  IMPASTO_ASSIGN_OR_RETURN(const Canvas canvas, Canvas::FromArchive(archive));
  // PNG/TIFF: the fused path writes the file's codes in the render pass (sweep.h
  // RenderDisplayInto); EXR keeps the float frame.
  IMPASTO_ASSIGN_OR_RETURN(const int bits, FileCodeBits(a.out, write));
  int width = 0, height = 0;
  if (bits == 8) {
    imaging::ImageU8 codes;
    IMPASTO_RETURN_IF_ERROR(RenderDisplayInto(archive, canvas, cmfs, req, &codes));
    IMPASTO_RETURN_IF_ERROR(WriteRender(codes, a.out, write));
    width = codes.width();
    height = codes.height();
  } else if (bits == 16) {
    imaging::ImageU16 codes;
    IMPASTO_RETURN_IF_ERROR(RenderDisplayInto(archive, canvas, cmfs, req, &codes));
    IMPASTO_RETURN_IF_ERROR(WriteRender(codes, a.out, write));
    width = codes.width();
    height = codes.height();
  } else {
    IMPASTO_ASSIGN_OR_RETURN(const imaging::ImageF image,
                             RenderDisplay(archive, canvas, cmfs, req));
    IMPASTO_RETURN_IF_ERROR(WriteRender(image, a.out, write));
    width = image.width();
    height = image.height();
  }
  if (summary) {
    *summary = "wrote " + a.out + " (" + std::to_string(width) + "x" + std::to_string(height) +
               ", " + OutputSpaceName(req.colour.space) +
               (archive.specular.present ? ", varnish lobe on)" : ", archive has no lobe)");
  }
  return OkStatus();
}

}  // namespace impasto::render
