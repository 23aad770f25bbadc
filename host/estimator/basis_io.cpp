// Reading and writing the basis file (format in basis_io.h).
#include "estimator/basis_io.h"

#include <cmath>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "common/atomic_file.h"
#include "common/paths.h"
#include "spectral/csv.h"
#include "spectral/sha256.h"

namespace impasto::estimator {
namespace {

constexpr int kN = spectral::kNumSamples;

// The canonical wavelength a row must carry; tolerance for a value printed with %.17g.
constexpr double kWavelengthToleranceNm = 1e-9;

}  // namespace

std::string BasisCsvText(const Basis& basis) {
  std::string out = "# Reflectance basis S_k(lambda) of the 3-D linear model, METHOD.md eq. (5)\n";
  out += "# " + basis.source + "\n";
  out += "wavelength_nm,S0,S1,S2\n";
  for (int l = 0; l < kN; ++l) {
    out += fmt::format("{:.17g},{:.17g},{:.17g},{:.17g}\n", spectral::kCanonicalGrid.WavelengthNm(l),
                       basis.functions[0][l], basis.functions[1][l], basis.functions[2][l]);
  }
  return out;
}

std::string BasisSidecarJson(const Basis& basis, const std::string& csv_text) {
  nlohmann::json j;
  j["name"] = "Impasto default reflectance basis";
  j["source"] = basis.source;
  j["units"] = "dimensionless; orthonormal in the plain sum over the 61 samples (no delta-lambda)";
  j["grid"] = "400-700 nm / 5 nm";
  j["licence"] = "derived from the reflectance sets named in source; see their sidecars";
  j["sha256"] = spectral::Sha256Hex(csv_text);
  j["method"] = "SVD of the uncentred (spectra x 61) matrix: PCA without mean removal "
                "(Tominaga & Tanaka section 4.1, Fig. 11); sign of each component set so "
                "its sum over wavelength is positive";
  j["variance_fraction"] = {basis.variance_fraction[0], basis.variance_fraction[1],
                            basis.variance_fraction[2]};
  j["generated_by"] = "impasto calibrate basis (host/cli/cmd_calibrate.cpp)";
  return j.dump(2) + "\n";
}

Status WriteBasisCsv(const Basis& basis, const std::filesystem::path& path) {
  for (const auto& f : basis.functions) {
    if (!f.AllFinite()) {
      return MakeError(ErrorCode::kNumerical, "basis holds NaN or Inf", path.string());
    }
  }
  const std::string csv = BasisCsvText(basis);
  IMPASTO_RETURN_IF_ERROR(WriteFileAtomically(path, csv));
  std::filesystem::path side = path;
  side += ".json";
  return WriteFileAtomically(side, BasisSidecarJson(basis, csv));
}

Result<Basis> LoadBasisCsv(const std::filesystem::path& path) {
  IMPASTO_ASSIGN_OR_RETURN(std::string text, spectral::ReadFileBytes(path));
  const std::vector<spectral::CsvRow> rows = spectral::ParseCsv(text);
  const std::string file = path.string();
  if (rows.empty()) return MakeError(ErrorCode::kParse, "empty basis file", file);
  const auto& header = rows[0].cells;
  if (header.size() != 4 || header[0] != "wavelength_nm") {
    return MakeError(ErrorCode::kParse, "header must be wavelength_nm,S0,S1,S2",
                     fmt::format("{}:{}", file, rows[0].line));
  }
  if (rows.size() != static_cast<size_t>(kN) + 1) {
    return MakeError(ErrorCode::kParse,
                     fmt::format("{} data rows; the basis needs one per wavelength 400-700 nm "
                                 "/ 5 nm ({})", rows.size() - 1, kN),
                     file);
  }
  Basis basis;
  basis.source = file;
  for (int l = 0; l < kN; ++l) {
    const spectral::CsvRow& row = rows[static_cast<size_t>(l) + 1];
    const std::string where = fmt::format("{}:{}", file, row.line);
    if (row.cells.size() != 4) {
      return MakeError(ErrorCode::kParse, fmt::format("{} cells, expected 4", row.cells.size()),
                       where);
    }
    auto wl = spectral::ParseNumber(row.cells[0], "wavelength_nm");
    if (!wl.ok()) return MakeError(ErrorCode::kParse, wl.error().message, where);
    if (std::abs(*wl - spectral::kCanonicalGrid.WavelengthNm(l)) > kWavelengthToleranceNm) {
      return MakeError(ErrorCode::kParse,
                       fmt::format("wavelength {} nm, expected {} nm (canonical grid)", *wl,
                                   spectral::kCanonicalGrid.WavelengthNm(l)),
                       where);
    }
    for (size_t c = 0; c < 3; ++c) {
      auto v = spectral::ParseNumber(row.cells[c + 1], header[c + 1]);
      if (!v.ok()) return MakeError(ErrorCode::kParse, v.error().message, where);
      basis.functions[c][l] = *v;
    }
  }
  std::filesystem::path side = path;
  side += ".json";
  std::error_code ec;
  if (std::filesystem::exists(side, ec)) {
    IMPASTO_ASSIGN_OR_RETURN(std::string side_text, spectral::ReadFileBytes(side));
    nlohmann::json j = nlohmann::json::parse(side_text, nullptr, /*allow_exceptions=*/false);
    if (j.is_discarded() || !j.is_object()) {
      return MakeError(ErrorCode::kParse, "sidecar is not a JSON object", side.string());
    }
    if (j.contains("sha256") && j["sha256"].is_string() &&
        j["sha256"].get<std::string>() != spectral::Sha256Hex(text)) {
      return MakeError(ErrorCode::kParse, "checksum differs from the sidecar's sha256 (the CSV "
                       "was edited; rebuild it with `impasto calibrate basis`)", file);
    }
    if (j.contains("source") && j["source"].is_string()) basis.source = j["source"];
    if (j.contains("variance_fraction") && j["variance_fraction"].is_array() &&
        j["variance_fraction"].size() == 3) {
      for (size_t c = 0; c < 3; ++c) {
        if (j["variance_fraction"][c].is_number()) {
          basis.variance_fraction[c] = j["variance_fraction"][c].get<double>();
        }
      }
    }
  }
  return basis;
}

std::filesystem::path DefaultBasisPath() {
  std::filesystem::path data = CalibrationDataDir().lexically_normal();
  if (data.filename().empty()) data = data.parent_path();  // a trailing separator
  return data.parent_path() / "basis" / "default_basis.csv";
}

}  // namespace impasto::estimator
