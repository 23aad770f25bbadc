// Spectral tables loaded from CSV files under calibration/data (or any user file), with the
// provenance their sidecar gives.  Loaded once into immutable objects.
#pragma once

#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "common/result.h"
#include "spectral/spectrum.h"

namespace impasto::spectral {

// From the sidecar `<table>.csv.json`: where the numbers come from and under which terms.
struct Provenance {
  std::string source;   // citation (document, DOI, package and version)
  std::string units;    // e.g. "relative spectral power, 100 at 560 nm"
  std::string licence;
  std::string sha256;   // of the CSV file, checked on load when present
  std::string grid;     // the grid as published, e.g. "360-830 nm / 1 nm"
};

// Named spectra, all resampled onto the canonical grid.
class SpectralTable {
 public:
  SpectralTable() = default;
  SpectralTable(std::string name, std::vector<std::string> names, std::vector<Spectrum> spectra,
                Provenance provenance);

  const std::string& name() const { return name_; }
  const std::vector<std::string>& names() const { return names_; }
  const std::vector<Spectrum>& spectra() const { return spectra_; }
  size_t size() const { return spectra_.size(); }
  const Spectrum& at(size_t i) const { return spectra_.at(i); }
  const Provenance& provenance() const { return provenance_; }

  // Exact name match first, then case-insensitive.
  Result<const Spectrum*> Find(std::string_view name) const;

 private:
  std::string name_;
  std::vector<std::string> names_;
  std::vector<Spectrum> spectra_;
  Provenance provenance_;
};

// Loads a CSV table.  Two layouts, told apart by the first header cell:
//  * "wavelength_nm,<name1>,<name2>,..." — one row per wavelength, one column per spectrum
//    (CMFs, illuminants, camera sensitivities);
//  * "name,<wl1>,<wl2>,..." — one row per spectrum, one column per wavelength (reflectance
//    sets, user palettes).
// Lines starting with '#' are comments.  Any grid covering 400-700 nm is accepted and
// resampled.  Errors name the file and the line: non-monotonic wavelengths, NaN/Inf, a
// missing or extra column, a grid not covering 400-700 nm, a bad sidecar checksum.
Result<SpectralTable> LoadSpectralTable(const std::filesystem::path& csv_path,
                                        const ResampleOptions& options = {});

}  // namespace impasto::spectral
