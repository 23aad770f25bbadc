// Writing spectral tables (for calibration bundles, fitted bases, exported palettes) in the
// layout LoadSpectralTable reads, with a sidecar whose checksum matches.  Both files are
// written atomically.
#pragma once

#include <filesystem>

#include "common/result.h"
#include "spectral/table.h"

namespace impasto::spectral {

// Writes `table` on the canonical grid as "wavelength_nm,<names...>" rows with 17 significant
// digits (exact round trip), and `<csv>.json` with the table's provenance, its name, the grid
// and the SHA-256 of the CSV.  Names must be non-empty and free of commas and newlines.
Status SaveSpectralTable(const std::filesystem::path& csv_path, const SpectralTable& table);

}  // namespace impasto::spectral
