#include <cerrno>
#include <charconv>
#include <cmath>
#include <fstream>
#include <set>
#include <sstream>
#include <system_error>

#include "imaging/stack_internal.h"
#include "imaging/stack_io.h"

namespace impasto::imaging {
namespace fs = std::filesystem;

namespace internal {

Result<std::vector<std::string>> ReadLines(const fs::path& path) {
  std::ifstream f(path);
  if (!f) return MakeError(ErrorCode::kNotFound, "cannot open file", path.string());
  std::vector<std::string> lines;
  std::string line;
  while (std::getline(f, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (!line.empty() && line.front() == '#') line.clear();
    lines.push_back(line);
  }
  if (f.bad()) return MakeError(ErrorCode::kIo, "read failed", path.string());
  return lines;
}

Result<std::vector<double>> ParseNumbers(const std::string& line, size_t n,
                                         const std::string& where) {
  std::vector<double> out;
  const char* p = line.data();
  const char* end = p + line.size();
  while (true) {
    while (p < end && (*p == ' ' || *p == '\t' || *p == ',')) ++p;
    if (p == end) break;
    double v = 0.0;
    const auto [next, ec] = std::from_chars(p, end, v);
    if (ec != std::errc() || !std::isfinite(v)) {
      return MakeError(ErrorCode::kParse, "not a finite number: '" + std::string(p, end) + "'",
                       where);
    }
    out.push_back(v);
    p = next;
  }
  if (out.size() != n) {
    return MakeError(ErrorCode::kParse,
                     "expected " + std::to_string(n) + " numbers, found " +
                         std::to_string(out.size()),
                     where);
  }
  return out;
}

Result<std::vector<int>> SelectLamps(const std::vector<int>& lights, int count,
                                     const std::string& source) {
  std::vector<int> picked;
  if (lights.empty()) {
    for (int i = 0; i < count; ++i) picked.push_back(i);
    return picked;
  }
  std::set<int> seen;
  for (const int l : lights) {
    if (l < 1 || l > count) {
      return MakeError(ErrorCode::kOutOfRange,
                       "light " + std::to_string(l) + " does not exist (1-based, " +
                           std::to_string(count) + " lights)",
                       source);
    }
    if (!seen.insert(l).second) {
      return MakeError(ErrorCode::kInvalidArgument, "light " + std::to_string(l) + " repeated",
                       source);
    }
    picked.push_back(l - 1);
  }
  return picked;
}

Result<Eigen::Vector3d> UnitDirection(const std::vector<double>& v, double tolerance,
                                      const std::string& where) {
  const Eigen::Vector3d d(v.at(0), v.at(1), v.at(2));
  const double norm = d.norm();
  if (!(std::abs(norm - 1.0) <= tolerance)) {
    return MakeError(ErrorCode::kOutOfRange,
                     "light direction has length " + std::to_string(norm) + ", expected 1",
                     where);
  }
  return Eigen::Vector3d(d / norm);
}

Status ValidateWithSource(const Stack& stack, const std::string& source) {
  Status st = ValidateStack(stack);
  if (st.ok()) return st;
  Error e = st.error();
  // Stack-wide errors carry stack.source; frame errors carry the frame's file name.
  e.where = (e.where.empty() || e.where == stack.source) ? source : source + ": " + e.where;
  return e;
}

}  // namespace internal

Result<std::vector<int>> ParseLightList(std::string_view text) {
  std::vector<int> out;
  std::stringstream ss{std::string(text)};
  std::string item;
  while (std::getline(ss, item, ',')) {
    const auto b = item.find_first_not_of(" \t");
    const auto e = item.find_last_not_of(" \t");
    const std::string t = b == std::string::npos ? "" : item.substr(b, e - b + 1);
    int v = 0;
    const auto [p, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
    if (t.empty() || ec != std::errc() || p != t.data() + t.size()) {
      return MakeError(ErrorCode::kInvalidArgument,
                       "'" + t + "' is not a light number (expected e.g. 52,92,80)", "--lights");
    }
    out.push_back(v);
  }
  if (out.empty()) return MakeError(ErrorCode::kInvalidArgument, "no lights given", "--lights");
  return out;
}

Result<Stack> ReadStack(const fs::path& path, const StackReadOptions& options) {
  std::error_code ec;
  if (!fs::exists(path, ec)) {
    return MakeError(ErrorCode::kNotFound, "stack path does not exist", path.string());
  }
  if (fs::is_regular_file(path, ec)) {
    const std::string ext = path.extension().string();
    if (ext == ".json") return ReadManifestStack(path, options);
    if (ext == ".lp" || ext == ".LP") return ReadRtiStack(path, options);
    return MakeError(ErrorCode::kInvalidArgument,
                     "not a stack: expected a directory, a manifest .json or an .lp file",
                     path.string());
  }
  if (fs::exists(path / "manifest.json", ec)) return ReadManifestStack(path, options);
  if (fs::exists(path / "light_directions.txt", ec)) return ReadDiligentStack(path, options);
  for (const auto& entry : fs::directory_iterator(path, ec)) {
    if (entry.path().extension() == ".lp") return ReadRtiStack(path, options);
  }
  return MakeError(ErrorCode::kNotFound,
                   "no stack found: the directory has no manifest.json, no "
                   "light_directions.txt (DiLiGenT) and no .lp file (RTI)",
                   path.string());
}

Status ValidateStack(const Stack& stack) {
  const std::string& where = stack.source;
  if (stack.frames.empty()) return MakeError(ErrorCode::kInvalidArgument, "stack has no frames", where);
  const ImageU16& first = stack.frames.front().image;
  if (first.empty()) {
    return MakeError(ErrorCode::kInvalidArgument, "frame is empty", stack.frames.front().file);
  }
  if (first.channels() != 1 && first.channels() != 3) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "frames must have 1 or 3 channels, this one has " +
                         std::to_string(first.channels()),
                     stack.frames.front().file);
  }
  const std::string size = std::to_string(first.width()) + "x" + std::to_string(first.height());
  for (const Frame& f : stack.frames) {
    if (!f.image.SameShape(first)) {
      return MakeError(ErrorCode::kInvalidArgument,
                       "frame is " + std::to_string(f.image.width()) + "x" +
                           std::to_string(f.image.height()) + "x" +
                           std::to_string(f.image.channels()) + ", the first frame (" +
                           stack.frames.front().file + ") is " + size + "x" +
                           std::to_string(first.channels()),
                       f.file);
    }
    const Eigen::Vector3d& d = f.lamp.direction;
    if (!d.allFinite() || std::abs(d.norm() - 1.0) > 1e-6) {
      return MakeError(ErrorCode::kOutOfRange, "lamp direction is not a finite unit vector",
                       f.file);
    }
    for (const double s : f.lamp.rgb_intensity) {
      if (!std::isfinite(s) || s <= 0.0) {
        return MakeError(ErrorCode::kOutOfRange, "lamp rgb_intensity must be finite and > 0",
                         f.file);
      }
    }
    if (f.lamp.position_mm && !f.lamp.position_mm->allFinite()) {
      return MakeError(ErrorCode::kOutOfRange, "lamp position_mm is not finite", f.file);
    }
  }
  if (!stack.white.empty() && stack.white.size() != stack.frames.size()) {
    return MakeError(ErrorCode::kInvalidArgument,
                     std::to_string(stack.white.size()) + " white frames for " +
                         std::to_string(stack.frames.size()) + " frames (need one per frame)",
                     where);
  }
  for (size_t i = 0; i < stack.white.size(); ++i) {
    if (!stack.white[i].SameShape(first)) {
      return MakeError(ErrorCode::kInvalidArgument,
                       "white frame " + std::to_string(i + 1) + " does not match the frames (" +
                           size + ")",
                       where);
    }
  }
  if (stack.dark && !stack.dark->SameShape(first)) {
    return MakeError(ErrorCode::kInvalidArgument, "dark frame does not match the frames (" + size + ")",
                     where);
  }
  if (stack.mask && !(stack.mask->SameSize(first) && stack.mask->channels() == 1)) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "mask must be one channel of the frames' size (" + size + ")", where);
  }
  if (!(stack.black_level >= 0.0 && stack.black_level < stack.white_level &&
        stack.white_level <= 65535.0)) {
    return MakeError(ErrorCode::kOutOfRange,
                     "need 0 <= black_level < white_level <= 65535", where);
  }
  return OkStatus();
}

}  // namespace impasto::imaging
