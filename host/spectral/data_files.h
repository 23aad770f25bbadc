// Loading the project's own tables from calibration/data (shared by library.cpp and the
// CCT illuminants).  Library tables must carry a sidecar with a source and a checksum.
#pragma once

#include <string_view>

#include "common/result.h"
#include "spectral/table.h"

namespace impasto::spectral {

// `relative` is a path under CalibrationDataDir(), e.g. "illuminants/D65.csv".
Result<SpectralTable> LoadLibraryTable(std::string_view relative);

}  // namespace impasto::spectral
