#include "spectral/table.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <map>
#include <utility>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "common/atomic_file.h"
#include "spectral/csv.h"
#include "spectral/resample.h"
#include "spectral/sha256.h"
#include "spectral/table_writer.h"

namespace impasto::spectral {
namespace {

std::string Where(const std::filesystem::path& path, int line) {
  return fmt::format("{}:{}", path.string(), line);
}

bool EqualsIgnoreCase(std::string_view a, std::string_view b) {
  return a.size() == b.size() &&
         std::equal(a.begin(), a.end(), b.begin(), [](char x, char y) {
           return std::tolower(static_cast<unsigned char>(x)) ==
                  std::tolower(static_cast<unsigned char>(y));
         });
}

// Reads `<csv>.json` if present.  A sidecar that exists but is malformed is an error (a
// provenance record that cannot be read is not one to trust); an absent sidecar gives an empty
// Provenance, which user files may have and the library's own tables may not (library.cpp).
Result<std::pair<Provenance, std::string>> ReadSidecar(const std::filesystem::path& csv_path,
                                                       std::string_view csv_bytes) {
  std::filesystem::path side = csv_path;
  side += ".json";
  std::error_code ec;
  Provenance p;
  std::string name;
  if (!std::filesystem::exists(side, ec)) return std::make_pair(p, name);
  IMPASTO_ASSIGN_OR_RETURN(std::string text, ReadFileBytes(side));
  const nlohmann::json j = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded() || !j.is_object()) {
    return MakeError(ErrorCode::kParse, "sidecar is not a JSON object", side.string());
  }
  const std::pair<const char*, std::string*> fields[] = {
      {"source", &p.source}, {"units", &p.units}, {"licence", &p.licence},
      {"sha256", &p.sha256}, {"grid", &p.grid},   {"name", &name}};
  for (const auto& [key, out] : fields) {
    if (!j.contains(key)) continue;
    if (!j[key].is_string()) {
      return MakeError(ErrorCode::kParse, fmt::format("field '{}' is not a string", key),
                       side.string());
    }
    *out = j[key].get<std::string>();
  }
  if (!p.sha256.empty()) {
    const std::string actual = Sha256Hex(csv_bytes);
    if (!EqualsIgnoreCase(actual, p.sha256)) {
      return MakeError(ErrorCode::kParse,
                       fmt::format("field 'sha256' is {} but {} hashes to {}: the table was "
                                   "edited without regenerating its sidecar",
                                   p.sha256, csv_path.filename().string(), actual),
                       side.string());
    }
  }
  return std::make_pair(p, name);
}

Status CheckCellCount(const CsvRow& row, size_t expected, const std::filesystem::path& path) {
  if (row.cells.size() == expected) return OkStatus();
  return MakeError(ErrorCode::kParse,
                   fmt::format("{} cells but the header has {} ({})", row.cells.size(),
                               expected, row.cells.size() < expected ? "missing column"
                                                                     : "extra column"),
                   Where(path, row.line));
}

Status CheckName(const std::string& name, int line, std::map<std::string, int>& seen,
                 const std::filesystem::path& path) {
  if (name.empty()) {
    return MakeError(ErrorCode::kParse, "empty spectrum name", Where(path, line));
  }
  const auto [it, inserted] = seen.emplace(name, line);
  if (!inserted) {
    return MakeError(ErrorCode::kParse,
                     fmt::format("duplicate name '{}' (first on line {})", name, it->second),
                     Where(path, line));
  }
  return OkStatus();
}

Result<double> Number(const std::string& cell, std::string_view column,
                      const std::filesystem::path& path, int line) {
  Result<double> v = ParseNumber(cell, column);
  if (!v.ok()) return MakeError(v.error().code, v.error().message, Where(path, line));
  return v;
}

Status CheckIncreasing(double prev, double next, const std::filesystem::path& path, int line,
                       std::string_view what) {
  if (next > prev) return OkStatus();
  return MakeError(ErrorCode::kParse,
                   fmt::format("wavelengths not strictly increasing: {} {:g} nm after {:g} nm",
                               what, next, prev),
                   Where(path, line));
}

// "380-780 nm / 5 nm" for a uniform grid, else "395-702 nm, 8 samples (non-uniform)".
std::string DescribeGrid(const std::vector<double>& wl) {
  if (wl.size() < 2) return {};
  const double step = wl[1] - wl[0];
  for (size_t i = 2; i < wl.size(); ++i) {
    if (std::abs(wl[i] - wl[i - 1] - step) > 1e-6 * step) {
      return fmt::format("{:g}-{:g} nm, {} samples (non-uniform)", wl.front(), wl.back(),
                         wl.size());
    }
  }
  return fmt::format("{:g}-{:g} nm / {:g} nm", wl.front(), wl.back(), step);
}

}  // namespace

SpectralTable::SpectralTable(std::string name, std::vector<std::string> names,
                             std::vector<Spectrum> spectra, Provenance provenance)
    : name_(std::move(name)),
      names_(std::move(names)),
      spectra_(std::move(spectra)),
      provenance_(std::move(provenance)) {}

Result<const Spectrum*> SpectralTable::Find(std::string_view name) const {
  for (size_t i = 0; i < names_.size(); ++i) {
    if (names_[i] == name) return &spectra_[i];
  }
  for (size_t i = 0; i < names_.size(); ++i) {
    if (EqualsIgnoreCase(names_[i], name)) return &spectra_[i];
  }
  std::string known;
  for (const std::string& n : names_) known += (known.empty() ? "" : ", ") + n;
  return MakeError(ErrorCode::kNotFound,
                   fmt::format("no spectrum named '{}'; the table has: {}", name, known),
                   name_);
}

Result<SpectralTable> LoadSpectralTable(const std::filesystem::path& csv_path,
                                        const ResampleOptions& options) {
  IMPASTO_ASSIGN_OR_RETURN(std::string bytes, ReadFileBytes(csv_path));
  IMPASTO_ASSIGN_OR_RETURN(auto sidecar, ReadSidecar(csv_path, bytes));
  const std::vector<CsvRow> rows = ParseCsv(bytes);
  if (rows.empty()) {
    return MakeError(ErrorCode::kParse, "no header line (the file is empty or all comments)",
                     csv_path.string());
  }
  const CsvRow& header = rows.front();
  const std::string& first = header.cells.front();
  const bool by_wavelength = EqualsIgnoreCase(first, "wavelength_nm");
  if (!by_wavelength && !EqualsIgnoreCase(first, "name")) {
    return MakeError(ErrorCode::kParse,
                     fmt::format("first header cell is '{}'; expected 'wavelength_nm' (one row "
                                 "per wavelength) or 'name' (one row per spectrum)", first),
                     Where(csv_path, header.line));
  }
  if (header.cells.size() < 2) {
    return MakeError(ErrorCode::kParse, "the header names no spectrum column",
                     Where(csv_path, header.line));
  }
  if (rows.size() < 2) {
    return MakeError(ErrorCode::kParse, "no data rows after the header",
                     Where(csv_path, header.line));
  }
  const size_t ncol = header.cells.size();
  std::vector<std::string> names;
  std::vector<std::vector<double>> values;  // one vector per spectrum
  std::vector<double> wavelengths;
  std::vector<int> spectrum_lines;          // where each spectrum is, for resample errors
  std::map<std::string, int> seen;

  if (by_wavelength) {
    for (size_t c = 1; c < ncol; ++c) {
      IMPASTO_RETURN_IF_ERROR(CheckName(header.cells[c], header.line, seen, csv_path));
      names.push_back(header.cells[c]);
    }
    values.resize(names.size());
    for (size_t r = 1; r < rows.size(); ++r) {
      const CsvRow& row = rows[r];
      IMPASTO_RETURN_IF_ERROR(CheckCellCount(row, ncol, csv_path));
      IMPASTO_ASSIGN_OR_RETURN(double wl, Number(row.cells[0], "wavelength_nm", csv_path,
                                                 row.line));
      if (!wavelengths.empty()) {
        IMPASTO_RETURN_IF_ERROR(
            CheckIncreasing(wavelengths.back(), wl, csv_path, row.line, "row at"));
      }
      wavelengths.push_back(wl);
      for (size_t c = 1; c < ncol; ++c) {
        IMPASTO_ASSIGN_OR_RETURN(double v, Number(row.cells[c], names[c - 1], csv_path,
                                                  row.line));
        values[c - 1].push_back(v);
      }
    }
    spectrum_lines.assign(names.size(), header.line);
  } else {
    for (size_t c = 1; c < ncol; ++c) {
      IMPASTO_ASSIGN_OR_RETURN(double wl, Number(header.cells[c], fmt::format("#{}", c + 1),
                                                 csv_path, header.line));
      if (!wavelengths.empty()) {
        IMPASTO_RETURN_IF_ERROR(
            CheckIncreasing(wavelengths.back(), wl, csv_path, header.line, "column"));
      }
      wavelengths.push_back(wl);
    }
    for (size_t r = 1; r < rows.size(); ++r) {
      const CsvRow& row = rows[r];
      IMPASTO_RETURN_IF_ERROR(CheckCellCount(row, ncol, csv_path));
      IMPASTO_RETURN_IF_ERROR(CheckName(row.cells[0], row.line, seen, csv_path));
      names.push_back(row.cells[0]);
      std::vector<double> v;
      v.reserve(ncol - 1);
      for (size_t c = 1; c < ncol; ++c) {
        IMPASTO_ASSIGN_OR_RETURN(double x, Number(row.cells[c], header.cells[c] + " nm",
                                                  csv_path, row.line));
        v.push_back(x);
      }
      values.push_back(std::move(v));
      spectrum_lines.push_back(row.line);
    }
  }

  std::vector<Spectrum> spectra;
  spectra.reserve(names.size());
  for (size_t i = 0; i < names.size(); ++i) {
    Result<Spectrum> s = ResampleToCanonical(wavelengths, values[i],
                                             Where(csv_path, spectrum_lines[i]), options);
    if (!s.ok()) {
      return MakeError(s.error().code, fmt::format("'{}': {}", names[i], s.error().message),
                       s.error().where);
    }
    spectra.push_back(*s);
  }
  auto [provenance, table_name] = std::move(sidecar);
  if (table_name.empty()) table_name = csv_path.stem().string();
  if (provenance.grid.empty()) provenance.grid = DescribeGrid(wavelengths);
  return SpectralTable(std::move(table_name), std::move(names), std::move(spectra),
                       std::move(provenance));
}

Status SaveSpectralTable(const std::filesystem::path& csv_path, const SpectralTable& table) {
  if (table.size() == 0) {
    return MakeError(ErrorCode::kInvalidArgument, "table has no spectra", csv_path.string());
  }
  std::string text = "wavelength_nm";
  for (const std::string& name : table.names()) {
    if (name.empty() || name.find_first_of(",\n\r") != std::string::npos ||
        name.front() == '#') {
      return MakeError(ErrorCode::kInvalidArgument,
                       fmt::format("spectrum name '{}' cannot be written to CSV", name),
                       csv_path.string());
    }
    text += "," + name;
  }
  text += "\n";
  for (const Spectrum& s : table.spectra()) {
    if (!s.AllFinite()) {
      return MakeError(ErrorCode::kInvalidArgument, "a spectrum holds NaN or Inf",
                       csv_path.string());
    }
  }
  for (int i = 0; i < kNumSamples; ++i) {
    text += fmt::format("{:g}", kCanonicalGrid.WavelengthNm(i));
    for (const Spectrum& s : table.spectra()) text += fmt::format(",{:.17g}", s[i]);
    text += "\n";
  }
  const Provenance& p = table.provenance();
  nlohmann::json side = {{"name", table.name()},   {"source", p.source},
                         {"units", p.units},       {"licence", p.licence},
                         {"grid", "400-700 nm / 5 nm"}, {"sha256", Sha256Hex(text)}};
  IMPASTO_RETURN_IF_ERROR(WriteFileAtomically(csv_path, text));
  std::filesystem::path side_path = csv_path;
  side_path += ".json";
  return WriteFileAtomically(side_path, side.dump(2) + "\n");
}

}  // namespace impasto::spectral
