#include "render/view.h"
#include "render/parse.h"

#include <charconv>
#include <cmath>
#include <string>

namespace impasto::render {

namespace {

constexpr double kDegToRad = M_PI / 180.0;


}  // namespace

Result<View> ParseView(std::string_view spec) {
  const std::string where = "--view " + std::string(spec);
  View view;
  if (spec == "ortho") return view;
  view.orthographic = false;
  bool have_az = false, have_el = false;
  size_t pos = 0;
  while (pos <= spec.size()) {
    size_t comma = spec.find(',', pos);
    if (comma == std::string_view::npos) comma = spec.size();
    const std::string_view item = spec.substr(pos, comma - pos);
    const size_t eq = item.find('=');
    if (eq == std::string_view::npos) {
      return MakeError(ErrorCode::kInvalidArgument,
                       "expected 'ortho' or az=,el=[,dist=][,fov=], got '" + std::string(item) +
                           "'",
                       where);
    }
    const std::string key(item.substr(0, eq));
    IMPASTO_ASSIGN_OR_RETURN(const double v, ParseFiniteNumber(item.substr(eq + 1), where + " (" + key + ")"));
    if (key == "az") {
      view.azimuth_deg = v;
      have_az = true;
    } else if (key == "el") {
      view.elevation_deg = v;
      have_el = true;
    } else if (key == "dist") {
      view.distance_mm = v;
      if (v <= 0.0) return MakeError(ErrorCode::kOutOfRange, "dist must be > 0 mm", where);
    } else if (key == "fov") {
      view.fov_deg = v;
      if (v <= 0.0 || v >= 170.0) {
        return MakeError(ErrorCode::kOutOfRange, "fov must be in (0, 170) degrees", where);
      }
    } else {
      return MakeError(ErrorCode::kInvalidArgument,
                       "unknown key '" + key + "' (expected az, el, dist, fov)", where);
    }
    pos = comma + 1;
  }
  if (!have_az || !have_el) {
    return MakeError(ErrorCode::kInvalidArgument, "both az= and el= are needed", where);
  }
  if (view.elevation_deg <= 0.0 || view.elevation_deg > 90.0) {
    return MakeError(ErrorCode::kOutOfRange,
                     "elevation " + std::to_string(view.elevation_deg) +
                         " deg views the canvas edge-on or from behind (need 0 < el <= 90)",
                     where);
  }
  return view;
}

Status ValidateOutputSize(int width, int height, const std::string& where) {
  constexpr int kMaxSide = 32768;
  constexpr long long kMaxPixels = 1LL << 28;
  if (width < 1 || height < 1 || width > kMaxSide || height > kMaxSide ||
      static_cast<long long>(width) * height > kMaxPixels) {
    return MakeError(ErrorCode::kOutOfRange,
                     "size " + std::to_string(width) + "x" + std::to_string(height) +
                         " is outside 1..32768 per side and 2^28 pixels in all",
                     where);
  }
  return OkStatus();
}

Result<Eigen::Vector2i> ParseSize(std::string_view spec) {
  const std::string where = "--size " + std::string(spec);
  const size_t x = spec.find_first_of("xX");
  if (x == std::string_view::npos) {
    return MakeError(ErrorCode::kInvalidArgument, "expected WxH, e.g. 3840x2160", where);
  }
  long long w = 0, h = 0;
  const std::string_view a = spec.substr(0, x), b = spec.substr(x + 1);
  auto r1 = std::from_chars(a.data(), a.data() + a.size(), w);
  auto r2 = std::from_chars(b.data(), b.data() + b.size(), h);
  if (r1.ec != std::errc() || r1.ptr != a.data() + a.size() || r2.ec != std::errc() ||
      r2.ptr != b.data() + b.size()) {
    return MakeError(ErrorCode::kInvalidArgument, "expected WxH with integers", where);
  }
  if (w > 1 << 30 || h > 1 << 30 || w < 0 || h < 0) {
    return MakeError(ErrorCode::kOutOfRange, "size is absurdly large", where);
  }
  IMPASTO_RETURN_IF_ERROR(ValidateOutputSize(static_cast<int>(w), static_cast<int>(h), where));
  return Eigen::Vector2i(static_cast<int>(w), static_cast<int>(h));
}

Result<Camera> Camera::Create(const View& view, double canvas_width_mm, double canvas_height_mm,
                              int width_px, int height_px) {
  IMPASTO_RETURN_IF_ERROR(ValidateOutputSize(width_px, height_px, "output size"));
  if (!(canvas_width_mm > 0) || !(canvas_height_mm > 0)) {
    return MakeError(ErrorCode::kInvalidArgument, "canvas size must be > 0 mm", "canvas");
  }
  Camera c;
  c.width_ = width_px;
  c.height_ = height_px;
  c.orthographic_ = view.orthographic;
  if (view.orthographic) {
    // The whole canvas in the frame at equal pitch on both axes, centred (letterboxed when
    // the aspect ratios differ).
    c.pitch_mm_ = std::max(canvas_width_mm / width_px, canvas_height_mm / height_px);
    c.origin_mm_ = Eigen::Vector3d(0, 0, 1.0);
    return c;
  }
  if (view.elevation_deg <= 0.0 || view.elevation_deg > 90.0) {
    return MakeError(ErrorCode::kOutOfRange, "the viewpoint must be in front of the canvas",
                     "view elevation");
  }
  const double az = view.azimuth_deg * kDegToRad, el = view.elevation_deg * kDegToRad;
  const Eigen::Vector3d toward(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az),
                               std::sin(el));
  const double tan_half = std::tan(0.5 * view.fov_deg * kDegToRad);
  const double larger = std::max(width_px, height_px);
  c.half_x_ = tan_half * width_px / larger;
  c.half_y_ = tan_half * height_px / larger;
  double dist = view.distance_mm;
  if (dist == 0.0) {
    // Fit: the canvas's circumscribed circle inside the narrower half angle.
    dist = 0.5 * std::hypot(canvas_width_mm, canvas_height_mm) / std::min(c.half_x_, c.half_y_);
  }
  c.origin_mm_ = toward.normalized() * dist;
  c.forward_ = -toward.normalized();
  Eigen::Vector3d right = c.forward_.cross(Eigen::Vector3d::UnitY());
  // The canvas's up (+y) stays up in the image; looking along ±y use +z's projection instead.
  if (right.norm() < 1e-9) right = c.forward_.cross(Eigen::Vector3d::UnitZ());
  c.right_ = right.normalized();
  c.up_ = c.right_.cross(c.forward_).normalized();
  return c;
}

}  // namespace impasto::render
