// DiLiGenT object folders (Shi et al., CVPR 2016; ../shared/data/README.md).
//
// Frame convention, checked on ballPNG against Normal_gt.mat (diligent_test.cpp): the
// benchmark's light directions and normals share one camera frame with x to the right of the
// image, y toward the top row and z toward the camera.  That is Stack's frame, so directions
// are taken as stored (normalised; the file's rows are unit to 4 decimals).  The brightest
// pixel of the ball under each light has its ground-truth normal on the half vector of that
// light and the view, which pins the signs of x and y.
#include <cmath>
#include <system_error>

#include "imaging/image_io.h"
#include "imaging/stack_internal.h"
#include "imaging/stack_io.h"

namespace impasto::imaging {
namespace fs = std::filesystem;

namespace {

// The files hold 4 decimals, so a unit vector's stored length is within ~1e-4 of 1; 1e-2
// accepts that and refuses a column of the wrong file.
constexpr double kDirectionTolerance = 1e-2;

struct Rows {
  std::vector<std::string> lines;
  std::string where_prefix;  // "file:"
};

Result<Rows> ReadRows(const fs::path& path, size_t count_hint) {
  IMPASTO_ASSIGN_OR_RETURN(std::vector<std::string> lines, internal::ReadLines(path));
  // Trailing blank lines are formatting, not rows.
  while (!lines.empty() && lines.back().find_first_not_of(" \t") == std::string::npos) {
    lines.pop_back();
  }
  if (lines.empty()) return MakeError(ErrorCode::kParse, "file is empty", path.string());
  if (count_hint != 0 && lines.size() != count_hint) {
    return MakeError(ErrorCode::kParse,
                     std::to_string(lines.size()) + " rows, but filenames.txt lists " +
                         std::to_string(count_hint) + " images",
                     path.string());
  }
  return Rows{std::move(lines), path.string() + ":"};
}

}  // namespace

Result<Stack> ReadDiligentStack(const fs::path& dir, const StackReadOptions& options) {
  IMPASTO_ASSIGN_OR_RETURN(const Rows names, ReadRows(dir / "filenames.txt", 0));
  const size_t n = names.lines.size();
  IMPASTO_ASSIGN_OR_RETURN(const Rows dirs, ReadRows(dir / "light_directions.txt", n));
  IMPASTO_ASSIGN_OR_RETURN(const Rows ints, ReadRows(dir / "light_intensities.txt", n));
  IMPASTO_ASSIGN_OR_RETURN(const std::vector<int> picked,
                           internal::SelectLamps(options.lights, static_cast<int>(n),
                                                 (dir / "light_directions.txt").string()));

  Stack stack;
  stack.source = dir.string();
  stack.format = "diligent";
  stack.file_format = "png";
  stack.encoding = Encoding::kLinear;  // the benchmark's PNGs are linear 16-bit
  stack.bit_depth = 16;
  for (const int i : picked) {
    const std::string line_no = std::to_string(i + 1);
    Frame frame;
    std::string file = names.lines[static_cast<size_t>(i)];
    const auto b = file.find_first_not_of(" \t");
    const auto e = file.find_last_not_of(" \t");
    file = b == std::string::npos ? "" : file.substr(b, e - b + 1);
    if (file.empty()) {
      return MakeError(ErrorCode::kParse, "empty file name", names.where_prefix + line_no);
    }
    frame.file = file;
    IMPASTO_ASSIGN_OR_RETURN(
        const std::vector<double> d,
        internal::ParseNumbers(dirs.lines[static_cast<size_t>(i)], 3, dirs.where_prefix + line_no));
    IMPASTO_ASSIGN_OR_RETURN(frame.lamp.direction,
                             internal::UnitDirection(d, kDirectionTolerance,
                                                     dirs.where_prefix + line_no));
    IMPASTO_ASSIGN_OR_RETURN(
        const std::vector<double> s,
        internal::ParseNumbers(ints.lines[static_cast<size_t>(i)], 3, ints.where_prefix + line_no));
    for (int c = 0; c < 3; ++c) {
      if (s[static_cast<size_t>(c)] <= 0.0) {
        return MakeError(ErrorCode::kOutOfRange, "light intensity must be > 0",
                         ints.where_prefix + line_no);
      }
      frame.lamp.rgb_intensity[static_cast<size_t>(c)] = s[static_cast<size_t>(c)];
    }
    char name[16];
    std::snprintf(name, sizeof(name), "L%03d", i + 1);
    frame.lamp.name = name;
    IMPASTO_ASSIGN_OR_RETURN(frame.image, ReadImageU16(dir / file));
    if (frame.image.channels() == 4) {
      return MakeError(ErrorCode::kUnsupported, "frames with alpha are not supported",
                       (dir / file).string());
    }
    stack.frames.push_back(std::move(frame));
  }

  std::error_code ec;
  if (fs::exists(dir / "mask.png", ec)) {
    IMPASTO_ASSIGN_OR_RETURN(const ImageU16 m, ReadImageU16(dir / "mask.png"));
    // The benchmark's mask is an 8-bit RGB picture with equal channels; any nonzero channel
    // marks the object.
    ImageU16 mask(m.width(), m.height(), 1);
    for (int y = 0; y < m.height(); ++y) {
      for (int x = 0; x < m.width(); ++x) {
        uint16_t v = 0;
        for (int c = 0; c < m.channels(); ++c) v = std::max(v, m.at(x, y, c));
        mask.at(x, y) = v;
      }
    }
    if (!mask.SameSize(stack.frames.front().image)) {
      return MakeError(ErrorCode::kInvalidArgument,
                       "mask is " + std::to_string(mask.width()) + "x" +
                           std::to_string(mask.height()) + ", frames are " +
                           std::to_string(stack.width()) + "x" + std::to_string(stack.height()),
                       (dir / "mask.png").string());
    }
    stack.mask = std::move(mask);
  }
  IMPASTO_RETURN_IF_ERROR(internal::ValidateWithSource(stack, dir.string()));
  return stack;
}

}  // namespace impasto::imaging
