// The basis as a file, so the simulator and the renderer use exactly the basis the estimator
// built: calibration/basis/default_basis.csv (layout "wavelength_nm,S0,S1,S2", one row per
// canonical wavelength) plus the project's sidecar default_basis.csv.json (name, source,
// units, grid, sha256, and how the basis was built: sets, counts, variance fractions).
#pragma once

#include <filesystem>
#include <string>

#include "common/result.h"
#include "estimator/basis.h"

namespace impasto::estimator {

// The CSV text (17 significant digits, so the doubles read back bit-exact).
std::string BasisCsvText(const Basis& basis);
// The sidecar JSON for `csv_text`: provenance in the project's sidecar schema.
std::string BasisSidecarJson(const Basis& basis, const std::string& csv_text);

// Writes `path` and `path`.json, each atomically.
Status WriteBasisCsv(const Basis& basis, const std::filesystem::path& path);

// Reads a basis CSV (and its sidecar when present: the checksum is verified and the variance
// fractions and source restored).  Errors name the file and line.
Result<Basis> LoadBasisCsv(const std::filesystem::path& path);

// calibration/basis/default_basis.csv under the source or install tree.
std::filesystem::path DefaultBasisPath();

}  // namespace impasto::estimator
