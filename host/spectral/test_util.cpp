#include "spectral/test_util.h"

#include <unistd.h>

#include <fstream>

#include <gtest/gtest.h>

#include "common/paths.h"
#include "spectral/csv.h"

namespace impasto::spectral::testing {

double GoldenTable::At(const std::string& row, const std::string& column) const {
  const auto r = rows.find(row);
  for (size_t c = 0; c < columns.size(); ++c) {
    if (columns[c] == column && r != rows.end()) return r->second.at(c);
  }
  ADD_FAILURE() << "golden value " << row << "/" << column << " not found";
  return 0.0;
}

GoldenTable ReadGolden(std::string_view relative) {
  GoldenTable g;
  const std::filesystem::path path = CalibrationDataDir() / std::filesystem::path(relative);
  auto bytes = ReadFileBytes(path);
  if (!bytes.ok()) {
    ADD_FAILURE() << bytes.error().ToString();
    return g;
  }
  const std::vector<CsvRow> rows = ParseCsv(*bytes);
  if (rows.empty()) {
    ADD_FAILURE() << path << " is empty";
    return g;
  }
  g.columns.assign(rows[0].cells.begin() + 1, rows[0].cells.end());
  for (size_t r = 1; r < rows.size(); ++r) {
    std::vector<double> v;
    for (size_t c = 1; c < rows[r].cells.size(); ++c) {
      auto x = ParseNumber(rows[r].cells[c], g.columns.at(c - 1));
      if (!x.ok()) {
        ADD_FAILURE() << path << ":" << rows[r].line << ": " << x.error().message;
        return {};
      }
      v.push_back(*x);
    }
    g.row_names.push_back(rows[r].cells[0]);
    g.rows[rows[r].cells[0]] = std::move(v);
  }
  return g;
}

namespace {

// One scratch folder per test process, removed when the process exits.
struct ScratchRoot {
  std::filesystem::path path = std::filesystem::temp_directory_path() /
                               ("impasto_spectral_test_" + std::to_string(::getpid()));
  ~ScratchRoot() {
    std::error_code ec;
    std::filesystem::remove_all(path, ec);
  }
};

}  // namespace

std::filesystem::path WriteTemp(std::string_view file_name, std::string_view text) {
  static const ScratchRoot root;
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  const std::filesystem::path dir =
      root.path / (std::string(info->test_suite_name()) + "." + info->name());
  std::filesystem::create_directories(dir);
  const std::filesystem::path path = dir / std::filesystem::path(file_name);
  std::filesystem::create_directories(path.parent_path());
  std::ofstream(path, std::ios::binary) << text;
  return path;
}

}  // namespace impasto::spectral::testing
