// FlatFieldSetup: validation of a stack and the constants of dark subtraction and the
// white-board flat-field, METHOD.md eqs (3) and (6):
//   I′_jc = (I_jc − D_c) / ((W_jc − D_c) / cos θ_Wj) × ρ_W,
// the board's output at normal incidence being (W − D)/cos θ_W (eq. 3, board normal = +z, so
// cos θ_Wj = l_j,z).  Without a white board (DiLiGenT) the frame is divided by the lamp's
// rgb_intensity and by the code range (white_level − black_level), so that ρ′ is a fraction of
// full scale as with a board; for a near lamp the 1/r² falloff is undone from its position.
#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "estimator/photometric.h"

namespace impasto::estimator {

namespace {

std::string FrameName(const imaging::Stack& stack, size_t i) {
  const auto& f = stack.frames[i];
  return "frame " + std::to_string(i + 1) + (f.file.empty() ? "" : " (" + f.file + ")");
}

// Read noise from a dark frame: MAD of horizontal neighbour differences (robust to fixed
// pattern and to ambient gradients), ×1.4826 for a Gaussian σ, /√2 for the difference.
void DarkStatistics(const imaging::ImageU16& dark, double black_level, double& sigma,
                    double& mean_above_black) {
  std::vector<float> diffs;
  double sum = 0.0;
  int64_t n = 0;
  const int step_y = std::max(1, dark.height() / 64);
  const int c = dark.channels() == 3 ? 1 : 0;
  for (int y = 0; y < dark.height(); y += step_y) {
    for (int x = 0; x + 1 < dark.width(); ++x) {
      const float a = dark.at(x, y, c);
      diffs.push_back(std::abs(dark.at(x + 1, y, c) - a));
      sum += a;
      ++n;
    }
  }
  if (diffs.empty()) {
    sigma = 0.0;
    mean_above_black = 0.0;
    return;
  }
  std::nth_element(diffs.begin(), diffs.begin() + diffs.size() / 2, diffs.end());
  sigma = 1.4826 * diffs[diffs.size() / 2] / std::sqrt(2.0);
  mean_above_black = sum / static_cast<double>(n) - black_level;
}

}  // namespace

Result<FlatFieldSetup> FlatFieldSetup::Create(const imaging::Stack& stack,
                                              const EstimatorOptions& options) {
  const std::string where = stack.source.empty() ? "stack" : stack.source;
  if (stack.frames.empty()) {
    return MakeError(ErrorCode::kInvalidArgument, "the stack has no frames", where);
  }
  if (stack.frames.size() < 3) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "photometric stereo needs at least 3 lights, the stack has " +
                         std::to_string(stack.frames.size()),
                     where);
  }
  if (stack.frames.size() > static_cast<size_t>(kMaxLights)) {
    return MakeError(ErrorCode::kUnsupported,
                     "at most " + std::to_string(kMaxLights) + " lights are supported, the " +
                         "stack has " + std::to_string(stack.frames.size()) +
                         " (pick a subset with --lights)",
                     where);
  }
  FlatFieldSetup s;
  const auto& first = stack.frames.front().image;
  s.width = first.width();
  s.height = first.height();
  s.channels = first.channels();
  s.lights = static_cast<int>(stack.frames.size());
  if (s.width <= 0 || s.height <= 0) {
    return MakeError(ErrorCode::kInvalidArgument, "empty image", where + ": " + FrameName(stack, 0));
  }
  if (s.channels != 1 && s.channels != 3) {
    return MakeError(ErrorCode::kUnsupported,
                     "frames must have 1 or 3 channels, not " + std::to_string(s.channels),
                     where + ": " + FrameName(stack, 0));
  }
  for (size_t i = 0; i < stack.frames.size(); ++i) {
    const auto& img = stack.frames[i].image;
    if (!img.SameShape(first)) {
      return MakeError(ErrorCode::kInvalidArgument,
                       "size " + std::to_string(img.width()) + "x" + std::to_string(img.height()) +
                           "x" + std::to_string(img.channels()) + " differs from frame 1's " +
                           std::to_string(s.width) + "x" + std::to_string(s.height) + "x" +
                           std::to_string(s.channels),
                       where + ": " + FrameName(stack, i));
    }
    s.frames.push_back(img.data());
  }
  if (!stack.white.empty()) {
    if (stack.white.size() != stack.frames.size()) {
      return MakeError(ErrorCode::kInvalidArgument,
                       std::to_string(stack.white.size()) + " white frames for " +
                           std::to_string(stack.frames.size()) + " frames (one per lamp needed)",
                       where + ": white");
    }
    for (size_t i = 0; i < stack.white.size(); ++i) {
      if (!stack.white[i].SameShape(first)) {
        return MakeError(ErrorCode::kInvalidArgument, "white frame size differs from the frames'",
                         where + ": white frame " + std::to_string(i + 1));
      }
      s.whites.push_back(stack.white[i].data());
    }
  }
  if (stack.dark) {
    const auto& d = *stack.dark;
    if (!d.SameSize(first) || (d.channels() != 1 && d.channels() != s.channels)) {
      return MakeError(ErrorCode::kInvalidArgument, "dark frame size or channels differ from the frames'",
                       where + ": dark");
    }
    s.dark = d.data();
    s.dark_channels = d.channels();
    DarkStatistics(d, stack.black_level, s.read_noise_codes, s.dark_mean_above_black_codes);
  }
  if (stack.mask) {
    if (!stack.mask->SameSize(first)) {
      return MakeError(ErrorCode::kInvalidArgument, "mask size differs from the frames'", where + ": mask");
    }
    s.mask = stack.mask->data();
    s.mask_channels = stack.mask->channels();
  }
  if (!std::isfinite(stack.black_level) || !std::isfinite(stack.white_level) ||
      stack.white_level <= stack.black_level) {
    return MakeError(ErrorCode::kInvalidArgument, "white_level must exceed black_level",
                     where + ": white_level");
  }
  if (!(stack.white_reflectance > 0.0 && stack.white_reflectance <= 1.5)) {
    return MakeError(ErrorCode::kOutOfRange, "white_reflectance must be in (0, 1.5]",
                     where + ": white_reflectance");
  }
  s.black_level = static_cast<float>(stack.black_level);
  s.white_reflectance = static_cast<float>(stack.white_reflectance);
  s.saturation_code = static_cast<float>(options.saturation_fraction * stack.white_level);
  // Noise floor: 5 σ of (I − D), the difference of two frames with read noise σ each (the
  // dark frame's noise is common to all lamps of a pixel, so it must be inside the floor).
  const double range = stack.white_level - stack.black_level;
  s.noise_floor_codes = static_cast<float>(
      options.noise_floor_codes >= 0.0 ? options.noise_floor_codes
                                       : std::max(5.0 * std::sqrt(2.0) * s.read_noise_codes, 1e-4 * range));

  int with_position = 0;
  for (size_t i = 0; i < stack.frames.size(); ++i) {
    const auto& lamp = stack.frames[i].lamp;
    const std::string lamp_where = where + ": " + FrameName(stack, i) + " lamp";
    const double norm = lamp.direction.norm();
    if (!std::isfinite(norm) || norm < 1e-9) {
      return MakeError(ErrorCode::kInvalidArgument, "lamp direction is zero or not finite",
                       lamp_where + ".direction");
    }
    const Eigen::Vector3d dir = lamp.direction / norm;
    if (!s.whites.empty() && dir.z() <= 1e-3) {
      return MakeError(ErrorCode::kOutOfRange,
                       "lamp at or below the board plane: the white board (eq. 3) cannot "
                       "normalise it",
                       lamp_where + ".direction");
    }
    s.centre_directions.push_back(dir.cast<float>());
    std::array<float, 3> inv{};
    for (int c = 0; c < 3; ++c) {
      const double v = lamp.rgb_intensity[static_cast<size_t>(c)];
      if (!std::isfinite(v) || v <= 0.0) {
        return MakeError(ErrorCode::kInvalidArgument, "rgb_intensity must be positive and finite",
                         lamp_where + ".rgb_intensity");
      }
      // Without a board, I′ = (I − D) / (rgb_intensity · (white_level − black_level)): the
      // full-scale division puts ρ′ in [0, 1]-ish units as the board's eq. (6) does, so the
      // bounded reflectance solve (bounds in reflectance units) does not clip σ on raw codes.
      const double scale = s.whites.empty() ? v * range : v;
      inv[static_cast<size_t>(c)] = static_cast<float>(1.0 / scale);
    }
    s.inv_intensity.push_back(inv);
    if (lamp.position_mm) {
      if (!lamp.position_mm->allFinite()) {
        return MakeError(ErrorCode::kInvalidArgument, "lamp position is not finite", lamp_where + ".position_mm");
      }
      ++with_position;
      s.positions_mm.push_back(*lamp.position_mm);
    }
  }
  // The near-light model needs every lamp's position and the canvas scale (issue: direction
  // and 1/r² vary across the canvas); otherwise all lamps are treated as distant.
  s.pixel_pitch_mm = stack.pixel_pitch_mm;
  s.near_lights = with_position == s.lights && stack.pixel_pitch_mm > 0.0;
  if (!s.near_lights) s.positions_mm.clear();
  if (s.near_lights) {
    for (size_t i = 0; i < s.positions_mm.size(); ++i) {
      if (s.positions_mm[i].z() <= 0.0) {
        return MakeError(ErrorCode::kOutOfRange, "near lamp must be above the canvas (z > 0)",
                         where + ": " + FrameName(stack, i) + " lamp.position_mm");
      }
    }
  }
  if (s.near_lights) {
    // Directions are held constant over a tile of T × T pixels; a lateral offset δ changes a
    // lamp's direction by at most δ / z_lamp, so T ≤ 2·tol·z_min / pitch keeps the error
    // within tol = EstimatorOptions::tile_direction_error_deg — at 0.02° (3.5e-4 rad) 3 px for
    // a lamp 1 m above a 0.2 mm pitch, at most 32 px (the row band of the pass).
    double z_min = std::numeric_limits<double>::max();
    for (const auto& p : s.positions_mm) z_min = std::min(z_min, p.z());
    const double tol_rad = options.tile_direction_error_deg * M_PI / 180.0;
    s.tile_px = std::clamp(static_cast<int>(2.0 * tol_rad * z_min / s.pixel_pitch_mm), 1, 32);
    s.tile_direction_error_deg = 0.5 * s.tile_px * s.pixel_pitch_mm / z_min * 180.0 / M_PI;
  }
  s.describe = std::to_string(s.lights) + " lights, " +
               (s.near_lights ? "near point sources (per-pixel direction)" : "distant") + ", " +
               (s.whites.empty() ? "no white board (divided by rgb_intensity × (white_level − black_level))"
                                 : "white-board flat-field (eq. 6)") +
               ", " + (s.dark ? "dark frame" : "black level " + std::to_string(stack.black_level));
  return s;
}

void FlatFieldSetup::DirectionsAt(double x_px, double y_px, std::vector<Eigen::Vector3f>& out) const {
  out.resize(static_cast<size_t>(lights));
  if (!near_lights) {
    out = centre_directions;
    return;
  }
  // Canvas frame: origin at the centre, x right, y up (image rows grow downward), mm.
  const Eigen::Vector3d p((x_px - 0.5 * width) * pixel_pitch_mm, (0.5 * height - y_px) * pixel_pitch_mm,
                          0.0);
  for (int j = 0; j < lights; ++j) {
    out[static_cast<size_t>(j)] = (positions_mm[static_cast<size_t>(j)] - p).normalized().cast<float>();
  }
}

}  // namespace impasto::estimator
