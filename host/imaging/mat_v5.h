// A small reader for MATLAB level-5 MAT-files (MathWorks, "MAT-File Format", R2018a §1),
// enough for DiLiGenT's ground truth: real numeric arrays, optionally inside miCOMPRESSED
// (zlib) elements, little-endian files.  Cell, struct, sparse, complex and character arrays
// are skipped when looking a name up, and refused when asked for by name.
#pragma once

#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "common/result.h"
#include "imaging/image.h"

namespace impasto::imaging {

struct MatArray {
  std::string name;
  std::vector<int> dims;        // MATLAB dimensions, e.g. {H, W, 3}
  std::vector<double> values;   // column-major (first index fastest), converted to double
};

// The numeric array called `name` (an empty name: the first numeric array in the file).
// Errors name the file and, where it applies, the variable.
Result<MatArray> ReadMatArray(const std::filesystem::path& path, std::string_view name = {});
// The same from the file's bytes; `where` names them in errors (ReadMatArray passes the path).
Result<MatArray> ParseMatArray(std::span<const uint8_t> bytes, std::string_view name,
                               const std::string& where);

// DiLiGenT's Normal_gt.mat: one H×W×3 double array of unit normals (zero outside the mask),
// column-major.  Returned as a W×H 3-channel ImageF, pixel (x, y) = MATLAB (y+1, x+1, :),
// components as stored: DiLiGenT's camera frame, which is the same as Stack's
// (x right, y up, z toward the camera; see docs/manifest.md "DiLiGenT folders").
Result<ImageF> ReadDiligentNormals(const std::filesystem::path& path);

}  // namespace impasto::imaging
