// Helpers shared by the spectral tests: golden-number files and scratch tables.
#pragma once

#include <filesystem>
#include <map>
#include <string>
#include <string_view>
#include <vector>

namespace impasto::spectral::testing {

// A golden CSV (header "name,col1,col2,..."), rows keyed by their first cell.  Fails the
// calling test (ADD_FAILURE) and returns an empty map when the file cannot be read.
struct GoldenTable {
  std::vector<std::string> columns;                   // without the first ("name")
  std::vector<std::string> row_names;                 // in file order
  std::map<std::string, std::vector<double>> rows;
  double At(const std::string& row, const std::string& column) const;
};
GoldenTable ReadGolden(std::string_view relative_to_data_dir);

// Writes `text` to a fresh file under the test's temporary directory and returns its path.
std::filesystem::path WriteTemp(std::string_view file_name, std::string_view text);

}  // namespace impasto::spectral::testing
