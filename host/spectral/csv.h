// A minimal CSV reader for spectral tables: comma-separated cells, '#' comment lines, blank
// lines skipped, CRLF tolerated, cells trimmed.  No quoting: names in tables hold no commas.
#pragma once

#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "common/result.h"

namespace impasto::spectral {

struct CsvRow {
  int line = 0;  // 1-based line number in the file
  std::vector<std::string> cells;
};

// Splits `text` into rows (comments and blank lines dropped, line numbers kept).
std::vector<CsvRow> ParseCsv(std::string_view text);

// Reads a whole file; errors name the path.
Result<std::string> ReadFileBytes(const std::filesystem::path& path);

// A cell as a finite double, strictly: the whole cell must be a number.  The error message
// says which column and what was found; the caller adds file:line.
Result<double> ParseNumber(std::string_view cell, std::string_view column);

}  // namespace impasto::spectral
