// Helpers shared by the stack readers (internal to impasto_imaging).
#pragma once

#include <array>
#include <filesystem>
#include <string>
#include <vector>

#include "common/result.h"
#include "imaging/stack.h"
#include "imaging/stack_io.h"

namespace impasto::imaging::internal {

// The lines of a text file, '\r' stripped; blank lines and lines starting with '#' are kept
// (as empty strings) so that line numbers in errors match an editor's.
Result<std::vector<std::string>> ReadLines(const std::filesystem::path& path);

// Exactly `n` finite numbers separated by whitespace; `where` is "file:line".
Result<std::vector<double>> ParseNumbers(const std::string& line, size_t n,
                                         const std::string& where);

// 0-based indices of the lamps to load: all of them in order when `lights` is empty, else
// the 1-based `lights` validated against `count` (range, duplicates).  `source` names the
// file the count came from, for the error message.
Result<std::vector<int>> SelectLamps(const std::vector<int>& lights, int count,
                                     const std::string& source);

// Unit vector from three numbers, refusing a zero or far-from-unit vector; `tolerance` is how
// far |v| may be from 1 before it is an error (RTI .lp files store |l| ≈ 0.97).
Result<Eigen::Vector3d> UnitDirection(const std::vector<double>& v, double tolerance,
                                      const std::string& where);

// ValidateStack's errors name the frame file; readers prefix where it lives ("<source>: ").
Status ValidateWithSource(const Stack& stack, const std::string& source);

}  // namespace impasto::imaging::internal
