#include "spectral/csv.h"

#include <charconv>
#include <cmath>
#include <fstream>
#include <sstream>
#include <system_error>

#include <fmt/format.h>

namespace impasto::spectral {
namespace {

std::string_view Trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) {
    s.remove_suffix(1);
  }
  return s;
}

}  // namespace

std::vector<CsvRow> ParseCsv(std::string_view text) {
  std::vector<CsvRow> rows;
  int line_no = 0;
  size_t pos = 0;
  while (pos <= text.size()) {
    const size_t end = text.find('\n', pos);
    std::string_view line =
        Trim(text.substr(pos, end == std::string_view::npos ? std::string_view::npos : end - pos));
    ++line_no;
    pos = end == std::string_view::npos ? text.size() + 1 : end + 1;
    if (line.empty() || line.front() == '#') continue;
    CsvRow row{line_no, {}};
    size_t start = 0;
    while (true) {
      const size_t comma = line.find(',', start);
      row.cells.emplace_back(Trim(line.substr(start, comma == std::string_view::npos
                                                         ? std::string_view::npos
                                                         : comma - start)));
      if (comma == std::string_view::npos) break;
      start = comma + 1;
    }
    rows.push_back(std::move(row));
  }
  return rows;
}

Result<std::string> ReadFileBytes(const std::filesystem::path& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    return MakeError(ErrorCode::kNotFound, "no such file", path.string());
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) return MakeError(ErrorCode::kIo, "cannot open for reading", path.string());
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) return MakeError(ErrorCode::kIo, "read failed", path.string());
  return ss.str();
}

Result<double> ParseNumber(std::string_view cell, std::string_view column) {
  if (cell.empty()) {
    return MakeError(ErrorCode::kParse, fmt::format("column '{}' is empty", column));
  }
  // from_chars rejects a leading '+', which some exporters write; accept it explicitly.
  std::string_view digits = cell.front() == '+' ? cell.substr(1) : cell;
  double v = 0.0;
  const auto [ptr, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), v);
  if (ec != std::errc() || ptr != digits.data() + digits.size()) {
    return MakeError(ErrorCode::kParse,
                     fmt::format("column '{}' is not a number: '{}'", column, cell));
  }
  if (!std::isfinite(v)) {
    return MakeError(ErrorCode::kParse,
                     fmt::format("column '{}' is not finite: '{}'", column, cell));
  }
  return v;
}

}  // namespace impasto::spectral
