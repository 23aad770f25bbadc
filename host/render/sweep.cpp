#include "render/sweep.h"

#include <charconv>
#include <cmath>
#include <cstdio>

namespace impasto::render {

namespace fs = std::filesystem;

Result<imaging::ImageF> RenderDisplay(const archive::Archive& archive, const Canvas& canvas,
                                      const spectral::Cmfs& cmfs, const DisplayRequest& request) {
  const int w = request.width_px > 0 ? request.width_px : canvas.width_px();
  const int h = request.height_px > 0 ? request.height_px : canvas.height_px();
  IMPASTO_ASSIGN_OR_RETURN(const Camera camera,
                           Camera::Create(request.view, canvas.width_mm(), canvas.height_mm(), w, h));
  const ResponseSet xyz = CieXyzResponse(cmfs);
  IMPASTO_ASSIGN_OR_RETURN(const Eigen::Matrix3d m,
                           OutputMatrix(request.colour, SceneWhite(request.lighting, xyz)));
  IMPASTO_ASSIGN_OR_RETURN(imaging::ImageF image,
                           Render(canvas, MaterialFromArchive(archive), request.lighting, camera,
                                  xyz, request.render));
  ApplyMatrix(m, &image);
  return image;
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
  std::vector<imaging::ImageF> frames;
  for (int i = 0; i < sweep.frames; ++i) {
    IMPASTO_ASSIGN_OR_RETURN(imaging::ImageF f,
                             RenderDisplay(archive, canvas, cmfs, SweepFrame(base, sweep, i)));
    frames.push_back(std::move(f));
  }
  for (int i = 0; i < sweep.frames; ++i) {
    IMPASTO_RETURN_IF_ERROR(WriteRender(frames[static_cast<size_t>(i)], FramePath(out, i), write));
  }
  if (animation) IMPASTO_RETURN_IF_ERROR(WriteAnimation(frames, *animation, write, 12.0));
  return OkStatus();
}

}  // namespace impasto::render
