// Applying a calibration bundle to a capture stack.
#include <algorithm>
#include <cmath>

#include "calib/bundle.h"

namespace impasto::calib {
namespace {

// Code values to 16-bit; with `add`, that frame is added first (one channel or as many as f).
imaging::ImageU16 ToU16(const imaging::ImageF& f, const imaging::ImageF* add = nullptr) {
  imaging::ImageU16 out(f.width(), f.height(), f.channels());
  const int c = f.channels();
  for (size_t i = 0; i < f.sample_count(); ++i) {
    double v = std::isfinite(f.data()[i]) ? f.data()[i] : 0.0;
    if (add != nullptr) {
      const size_t j = add->channels() == c ? i : i / static_cast<size_t>(c);
      if (std::isfinite(add->data()[j])) v += add->data()[j];
    }
    out.data()[i] = static_cast<uint16_t>(std::clamp(std::round(v), 0.0, 65535.0));
  }
  return out;
}

}  // namespace

Result<imaging::ImageU16> StackWhiteFrame(const Bundle& b, size_t lamp) {
  const std::string tag = " (calibration " + b.version_id + ")";
  if (lamp >= b.white.size()) {
    return MakeError(ErrorCode::kOutOfRange,
                     "no white frame for lamp index " + std::to_string(lamp) + ": the bundle has " +
                         std::to_string(b.white.size()) + tag,
                     b.dir.string());
  }
  const imaging::ImageF& wf = b.white[lamp];
  const std::string name = lamp < b.lamps.size() ? b.lamps[lamp].name : std::to_string(lamp);
  // ToU16 reads the dark at the white's pixel: a dark of another size would be read past.
  if (b.dark && (!b.dark->SameSize(wf) || (b.dark->channels() != 1 && b.dark->channels() != wf.channels()))) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "the dark frame's size or channels differ from white frame " + name + "'s" + tag,
                     b.dir.string());
  }
  return ToU16(wf, b.dark ? &*b.dark : nullptr);
}

Status ApplyBundle(const Bundle& b, imaging::Stack* stack) { return ApplyBundle(b, stack, {}); }

Status ApplyBundle(const Bundle& b, imaging::Stack* stack, std::vector<imaging::ImageU16> prepared,
                   std::optional<imaging::ImageU16> own_dark) {
  if (stack->frames.empty()) return MakeError(ErrorCode::kInvalidArgument, "the stack has no frames", stack->source);
  const std::string tag = " (calibration " + b.version_id + ")";
  // Lamp matching: by name; by order only when no frame's lamp name is in the bundle and the
  // counts agree (readers of plain folders name lamps after files).
  std::vector<int> match(stack->frames.size(), -1);
  int by_name = 0;
  for (size_t i = 0; i < stack->frames.size(); ++i) {
    for (size_t k = 0; k < b.lamps.size(); ++k) {
      if (b.lamps[k].name == stack->frames[i].lamp.name) match[i] = static_cast<int>(k), ++by_name;
    }
  }
  if (by_name == 0 && stack->frames.size() == b.lamps.size()) {
    for (size_t i = 0; i < match.size(); ++i) match[i] = static_cast<int>(i);
  }
  for (size_t i = 0; i < match.size(); ++i) {
    if (match[i] < 0) {
      return MakeError(ErrorCode::kNotFound,
                       "lamp \"" + stack->frames[i].lamp.name + "\" is not in the bundle" + tag,
                       stack->frames[i].file);
    }
  }
  const int w = stack->width(), h = stack->height();
  auto check_size = [&](const imaging::ImageF& im, const std::string& what) -> Status {
    if (im.width() != w || im.height() != h) {
      return MakeError(ErrorCode::kInvalidArgument,
                       what + " of the bundle is " + std::to_string(im.width()) + "x" +
                           std::to_string(im.height()) + ", the frames " + std::to_string(w) +
                           "x" + std::to_string(h) + tag,
                       stack->frames.front().file);
    }
    return OkStatus();
  };
  if (b.dark) IMPASTO_RETURN_IF_ERROR(check_size(*b.dark, "the dark frame"));
  const int white_channels = !b.white.empty() ? b.white.front().channels()
                             : !prepared.empty() ? prepared.front().channels() : 0;
  if (b.dark && b.dark->channels() != 1 && white_channels != 0 && b.dark->channels() != white_channels) {
    return MakeError(ErrorCode::kInvalidArgument, "the dark frame's channels differ from the white frames'" + tag,
                     b.dir.string());
  }
  std::vector<imaging::ImageU16> white;
  if (!prepared.empty()) {
    // Converted as the frames arrived (StackWhiteFrame): checked here as the converted ones are.
    if (prepared.size() != match.size()) {
      return MakeError(ErrorCode::kInvalidArgument,
                       std::to_string(prepared.size()) + " prepared white frames for " +
                           std::to_string(match.size()) + " frames" + tag,
                       stack->source);
    }
    for (size_t i = 0; i < prepared.size(); ++i) {
      if (prepared[i].width() != w || prepared[i].height() != h) {
        return MakeError(ErrorCode::kInvalidArgument,
                         "white frame " + b.lamps[static_cast<size_t>(match[i])].name + " is " +
                             std::to_string(prepared[i].width()) + "x" + std::to_string(prepared[i].height()) +
                             ", the frames " + std::to_string(w) + "x" + std::to_string(h) + tag,
                         stack->frames[i].file);
      }
    }
    white = std::move(prepared);
  } else if (!b.white.empty()) {
    for (size_t i = 0; i < match.size(); ++i) {
      const auto& wf = b.white[static_cast<size_t>(match[i])];
      IMPASTO_RETURN_IF_ERROR(check_size(wf, "white frame " + b.lamps[static_cast<size_t>(match[i])].name));
      // calibrate white stores the board dark-subtracted (white.h: WhiteSet::mean), but a
      // stack's white frames are raw captures from which the estimator subtracts the dark
      // frame itself (eqs 3, 6): the dark goes back on, or it would be subtracted twice.
      IMPASTO_ASSIGN_OR_RETURN(imaging::ImageU16 codes, StackWhiteFrame(b, static_cast<size_t>(match[i])));
      white.push_back(std::move(codes));
    }
  }
  // All checks passed: modify the stack.
  for (size_t i = 0; i < match.size(); ++i) {
    const BundleLamp& l = b.lamps[static_cast<size_t>(match[i])];
    stack->frames[i].lamp.direction = l.direction.normalized();
    stack->frames[i].lamp.position_mm = l.position_mm;
  }
  if (!white.empty()) stack->white = std::move(white);
  // A capture's own dark frame replaces the bundle's (a 24 MP conversion costs ~0.6 s).
  if (own_dark) stack->dark = std::move(*own_dark);
  else if (b.dark) stack->dark = ToU16(*b.dark);
  if (b.white_level) stack->white_level = *b.white_level;
  if (b.black_level) stack->black_level = *b.black_level;
  stack->white_reflectance = b.white_reflectance;
  if (b.camera) stack->camera = b.camera;
  if (b.illuminant) {
    stack->illuminant = b.illuminant;
    stack->illuminant_name = b.illuminant_name;
  }
  if (b.pixel_pitch_mm > 0.0) stack->pixel_pitch_mm = b.pixel_pitch_mm;
  stack->camera_distance_mm = b.camera_distance_mm;
  return OkStatus();
}

}  // namespace impasto::calib
