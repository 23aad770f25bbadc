#include "render/sweep.h"

#include <charconv>
#include <cmath>
#include <cstdio>

#include "render/fast_render.h"

namespace impasto::render {

namespace fs = std::filesystem;

namespace {

// The output's camera (the archive's size unless the request names one).
Result<Camera> DisplayCamera(const Canvas& canvas, const DisplayRequest& request) {
  const int w = request.width_px > 0 ? request.width_px : canvas.width_px();
  const int h = request.height_px > 0 ? request.height_px : canvas.height_px();
  return Camera::Create(request.view, canvas.width_mm(), canvas.height_mm(), w, h);
}

// Float frames get the matrix only (linear values, no transfer: FrameOutput), integer
// frames the codes of a file.
template <typename T>
Status RenderDisplayFrame(const archive::Archive& archive, const Canvas& canvas,
                          const spectral::Cmfs& cmfs, const DisplayRequest& request,
                          imaging::Image<T>* frame) {
  IMPASTO_ASSIGN_OR_RETURN(const Camera camera, DisplayCamera(canvas, request));
  const ResponseSet xyz = CieXyzResponse(cmfs);
  FrameOutput output;
  // Exposure and adaptation are linear, so they are in this one matrix (colour_out.h).
  IMPASTO_ASSIGN_OR_RETURN(output.matrix,
                           OutputMatrix(request.colour, SceneWhite(request.lighting, xyz)));
  output.srgb_transfer = UsesSrgbTransfer(request.colour.space);
  return RenderFrameInto(canvas, MaterialFromArchive(archive), request.lighting, camera, xyz,
                         request.render, output, frame);
}

// Renders every frame of the sequence into `frames` (codes or floats); nothing is written.
template <typename Frame, typename RenderFn>
Status RenderAll(const Sweep& sweep, const DisplayRequest& base, RenderFn render_one,
                 std::vector<Frame>* frames) {
  frames->resize(static_cast<size_t>(sweep.frames));
  for (int i = 0; i < sweep.frames; ++i) {
    Frame* frame = &(*frames)[static_cast<size_t>(i)];
    IMPASTO_RETURN_IF_ERROR(render_one(SweepFrame(base, sweep, i), frame));
  }
  return OkStatus();
}

template <typename Frame>
Status WriteAll(const std::vector<Frame>& frames, const fs::path& out, const WriteOptions& write) {
  for (size_t i = 0; i < frames.size(); ++i) {
    IMPASTO_RETURN_IF_ERROR(WriteRender(frames[i], FramePath(out, static_cast<int>(i)), write));
  }
  return OkStatus();
}

}  // namespace

Result<imaging::ImageF> RenderDisplay(const archive::Archive& archive, const Canvas& canvas,
                                      const spectral::Cmfs& cmfs, const DisplayRequest& request) {
  imaging::ImageF frame;
  IMPASTO_RETURN_IF_ERROR(RenderDisplayFrame(archive, canvas, cmfs, request, &frame));
  return frame;
}

Status RenderDisplayInto(const archive::Archive& archive, const Canvas& canvas,
                         const spectral::Cmfs& cmfs, const DisplayRequest& request,
                         imaging::ImageU8* frame) {
  return RenderDisplayFrame(archive, canvas, cmfs, request, frame);
}

Status RenderDisplayInto(const archive::Archive& archive, const Canvas& canvas,
                         const spectral::Cmfs& cmfs, const DisplayRequest& request,
                         imaging::ImageU16* frame) {
  return RenderDisplayFrame(archive, canvas, cmfs, request, frame);
}

Result<Sweep> ParseSweep(std::string_view spec) {
  const std::string where = "--sweep " + std::string(spec);
  const size_t colon = spec.find(':');
  if (colon == std::string_view::npos) {
    return MakeError(ErrorCode::kInvalidArgument, "expected light:N or view:N", where);
  }
  Sweep sweep;
  const std::string_view kind = spec.substr(0, colon), count = spec.substr(colon + 1);
  if (kind == "light") {
    sweep.kind = SweepKind::kLight;
  } else if (kind == "view") {
    sweep.kind = SweepKind::kView;
  } else {
    return MakeError(ErrorCode::kInvalidArgument, "sweep 'light' or 'view', not '" +
                                                      std::string(kind) + "'", where);
  }
  auto [ptr, ec] = std::from_chars(count.data(), count.data() + count.size(), sweep.frames);
  if (ec != std::errc() || ptr != count.data() + count.size() || sweep.frames < 2 ||
      sweep.frames > 3600) {
    return MakeError(ErrorCode::kOutOfRange, "frame count must be an integer in 2..3600", where);
  }
  return sweep;
}

DisplayRequest SweepFrame(const DisplayRequest& base, const Sweep& sweep, int i) {
  DisplayRequest r = base;
  const double turn = 2.0 * M_PI * i / sweep.frames;
  if (sweep.kind == SweepKind::kLight && !r.lighting.lights.empty()) {
    Light& l = r.lighting.lights.front();
    const Eigen::Vector3d& d = l.kind == LightKind::kPoint ? l.position_mm : l.direction;
    const double radius = std::hypot(d.x(), d.y());
    const double az0 = std::atan2(d.y(), d.x());
    const Eigen::Vector3d moved(radius * std::cos(az0 + turn), radius * std::sin(az0 + turn),
                                d.z());
    if (l.kind == LightKind::kPoint) {
      l.position_mm = moved;
    } else {
      l.direction = moved.normalized();
    }
  } else if (sweep.kind == SweepKind::kView) {
    if (r.view.orthographic) r.view = View{false, 0.0, 60.0, 0.0, 40.0};
    r.view.azimuth_deg += 360.0 * i / sweep.frames;
  }
  return r;
}

fs::path FramePath(const fs::path& out, int i) {
  char suffix[16];
  std::snprintf(suffix, sizeof(suffix), "_%04d", i);
  return out.parent_path() / (out.stem().string() + suffix + out.extension().string());
}

Status WriteSweep(const archive::Archive& archive, const spectral::Cmfs& cmfs,
                  const DisplayRequest& base, const Sweep& sweep, const fs::path& out,
                  const WriteOptions& write, const std::optional<fs::path>& animation) {
  if (sweep.kind == SweepKind::kLight && base.lighting.lights.empty()) {
    return MakeError(ErrorCode::kInvalidArgument, "a light sweep needs a --light", "--sweep");
  }
  IMPASTO_ASSIGN_OR_RETURN(const Canvas canvas, Canvas::FromArchive(archive));
  IMPASTO_ASSIGN_OR_RETURN(const int bits, FileCodeBits(out, write));
  // PNG/TIFF frames are codes from the fused path; EXR frames linear floats (the GIF's 8-bit
  // frames then quantised from them by WriteAnimation).
  auto render_one = [&](const DisplayRequest& r, auto* frame) {
    return RenderDisplayFrame(archive, canvas, cmfs, r, frame);
  };
  std::vector<imaging::ImageU8> gif;  // the animation's 8-bit frames, when asked for
  if (bits == 8) {
    IMPASTO_RETURN_IF_ERROR(RenderAll(sweep, base, render_one, &gif));
  } else if (bits == 16) {
    std::vector<imaging::ImageU16> frames;
    IMPASTO_RETURN_IF_ERROR(RenderAll(sweep, base, render_one, &frames));
    if (animation) IMPASTO_RETURN_IF_ERROR(RenderAll(sweep, base, render_one, &gif));
    IMPASTO_RETURN_IF_ERROR(WriteAll(frames, out, write));
  } else {
    std::vector<imaging::ImageF> frames;
    IMPASTO_RETURN_IF_ERROR(RenderAll(sweep, base, render_one, &frames));
    IMPASTO_RETURN_IF_ERROR(WriteAll(frames, out, write));
    if (animation) IMPASTO_RETURN_IF_ERROR(WriteAnimation(frames, *animation, write, 12.0));
    return OkStatus();
  }
  if (bits == 8) IMPASTO_RETURN_IF_ERROR(WriteAll(gif, out, write));
  if (animation) IMPASTO_RETURN_IF_ERROR(WriteAnimation(gif, *animation, write, 12.0));
  return OkStatus();
}

}  // namespace impasto::render
