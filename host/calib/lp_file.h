// The RTI light-position file (.lp) read by RTIBuilder, relight and the other RTI tools:
// first line the number of images, then one line per image "file x y z" with the unit light
// direction (x right, y up, z toward the camera — the same frame as the booth's).
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "common/result.h"

namespace impasto::calib {

struct LpEntry {
  std::string file;
  Eigen::Vector3d direction{0.0, 0.0, 1.0};
};

// Text of an .lp file (directions written with 6 decimals, as RTIBuilder does).
std::string LpText(const std::vector<LpEntry>& entries);
Status WriteLpFile(const std::vector<LpEntry>& entries, const std::filesystem::path& path);

// Parses .lp text.  The file name is everything before the last three numbers (names with
// spaces occur in files written on Windows).  Errors name `where` and the line: a bad count,
// a missing or non-numeric coordinate, a zero or non-finite vector, fewer lines than the
// count.  Directions are normalised (tools write them with 6 decimals).
Result<std::vector<LpEntry>> ParseLp(const std::string& text, const std::string& where);
Result<std::vector<LpEntry>> ReadLpFile(const std::filesystem::path& path);

}  // namespace impasto::calib
