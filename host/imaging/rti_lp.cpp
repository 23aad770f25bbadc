// RTI folders: an .lp light file ("count" on the first line, then "image x y z" per image;
// the layout RTIBuilder and ISTI-CNR relight use) beside 8-bit sRGB JPEGs.
// Directions are taken in Stack's frame (x right, y toward the top of the image, z toward
// the camera), the convention of those tools.  Checked on RealRTI item6 (rti_test.cpp): the
// normals they give are integrable with that handedness and not with a mirrored axis.  The RealRTI dome files store
// |l| ≈ 0.97 (their calibration), so lengths within kLengthTolerance of 1 are normalised.
#include <algorithm>
#include <sstream>
#include <system_error>

#include "imaging/image_io.h"
#include "imaging/stack_internal.h"
#include "imaging/stack_io.h"

namespace impasto::imaging {
namespace fs = std::filesystem;

namespace {

constexpr double kLengthTolerance = 0.1;

Result<fs::path> FindLpFile(const fs::path& path) {
  std::error_code ec;
  if (!fs::is_directory(path, ec)) return path;
  std::vector<fs::path> found;
  for (const auto& entry : fs::directory_iterator(path, ec)) {
    if (entry.path().extension() == ".lp") found.push_back(entry.path());
  }
  if (found.size() != 1) {
    return MakeError(ErrorCode::kInvalidArgument,
                     found.empty() ? std::string("no .lp file in the directory")
                                   : std::to_string(found.size()) +
                                         " .lp files in the directory; name one",
                     path.string());
  }
  return found.front();
}

// An .lp names images relative to itself; files written on Windows may carry a directory
// with backslashes, in which case the bare name beside the .lp is used.
fs::path ResolveImage(const fs::path& lp_dir, const std::string& name) {
  std::error_code ec;
  const fs::path direct = lp_dir / name;
  if (fs::exists(direct, ec)) return direct;
  const auto slash = name.find_last_of("/\\");
  return slash == std::string::npos ? direct : lp_dir / name.substr(slash + 1);
}

}  // namespace

Result<Stack> ReadRtiStack(const fs::path& path, const StackReadOptions& options) {
  IMPASTO_ASSIGN_OR_RETURN(const fs::path lp, FindLpFile(path));
  IMPASTO_ASSIGN_OR_RETURN(const std::vector<std::string> lines, internal::ReadLines(lp));
  const std::string prefix = lp.string() + ":";
  size_t li = 0;
  const auto blank = [](const std::string& s) {
    return s.find_first_not_of(" \t") == std::string::npos;
  };
  while (li < lines.size() && blank(lines[li])) ++li;
  if (li == lines.size()) return MakeError(ErrorCode::kParse, "file is empty", lp.string());
  IMPASTO_ASSIGN_OR_RETURN(const std::vector<double> count_v,
                           internal::ParseNumbers(lines[li], 1, prefix + std::to_string(li + 1)));
  const double count_d = count_v[0];
  if (count_d < 1 || count_d > 10000 || count_d != static_cast<int>(count_d)) {
    return MakeError(ErrorCode::kParse, "first line must be the image count",
                     prefix + std::to_string(li + 1));
  }
  const int count = static_cast<int>(count_d);
  ++li;

  struct Entry {
    std::string file;
    Eigen::Vector3d direction;
  };
  std::vector<Entry> entries;
  for (; li < lines.size() && static_cast<int>(entries.size()) < count; ++li) {
    if (blank(lines[li])) continue;
    const std::string where = prefix + std::to_string(li + 1);
    std::istringstream ss(lines[li]);
    std::string file;
    ss >> file;
    std::string rest;
    std::getline(ss, rest);
    IMPASTO_ASSIGN_OR_RETURN(const std::vector<double> d, internal::ParseNumbers(rest, 3, where));
    IMPASTO_ASSIGN_OR_RETURN(const Eigen::Vector3d dir,
                             internal::UnitDirection(d, kLengthTolerance, where));
    entries.push_back({file, dir});
  }
  if (static_cast<int>(entries.size()) != count) {
    return MakeError(ErrorCode::kParse,
                     "the first line says " + std::to_string(count) + " images, the file lists " +
                         std::to_string(entries.size()),
                     lp.string());
  }
  IMPASTO_ASSIGN_OR_RETURN(const std::vector<int> picked,
                           internal::SelectLamps(options.lights, count, lp.string()));

  Stack stack;
  stack.source = lp.string();
  stack.format = "rti-lp";
  stack.encoding = Encoding::kSrgb;
  stack.bit_depth = 8;
  ImageReadOptions read;
  read.srgb_decode = true;  // 8-bit sRGB -> 16-bit linear (IEC 61966-2-1), see image_io.h
  for (const int i : picked) {
    const Entry& e = entries[static_cast<size_t>(i)];
    Frame frame;
    frame.file = e.file;
    frame.lamp.name = fs::path(e.file).stem().string();
    frame.lamp.direction = e.direction;
    const fs::path file = ResolveImage(lp.parent_path(), e.file);
    IMPASTO_ASSIGN_OR_RETURN(frame.image, ReadImageU16(file, read));
    if (stack.file_format.empty()) {
      std::string ext = file.extension().string();
      std::transform(ext.begin(), ext.end(), ext.begin(),
                     [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
      stack.file_format = (ext == ".jpg" || ext == ".jpeg") ? "jpeg" : ext.substr(ext.empty() ? 0 : 1);
    }
    stack.frames.push_back(std::move(frame));
  }
  IMPASTO_RETURN_IF_ERROR(internal::ValidateWithSource(stack, lp.string()));
  return stack;
}

}  // namespace impasto::imaging
