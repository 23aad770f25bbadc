// Fuzzes spectral::LoadSpectralTable, the CSV reader of spectra (illuminants, cameras, CMFs,
// reflectance sets; both layouts), with the input as the CSV file and no sidecar.
// Invariants beyond "no crash":
//   - a refusal names the file (table.h: errors name the file and the line);
//   - every accepted spectrum is finite on the canonical grid;
//   - round trip: SaveSpectralTable of an accepted table (unless a name cannot be written
//     to CSV, which it refuses by design) loads back to the same names and values within
//     1e-12 relative (it writes 17 significant digits on the grid the table is held on).
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>

#include "fuzz_util.h"
#include "spectral/table.h"
#include "spectral/table_writer.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::filesystem::path dir = impasto::fuzz::FreshDir("spectral");
  const std::filesystem::path csv = dir / "table.csv";
  impasto::fuzz::WriteBytes(csv, std::string_view(reinterpret_cast<const char*>(data), size));
  const auto table = impasto::spectral::LoadSpectralTable(csv);
  if (!table.ok()) {
    impasto::fuzz::CheckErrorNames(table.error(), csv.string());
    return 0;
  }
  FUZZ_CHECK(table->size() == table->names().size() && table->size() > 0, "names per spectrum");
  for (const auto& s : table->spectra()) FUZZ_CHECK(s.AllFinite(), "finite spectrum");
  const std::filesystem::path out = dir / "saved.csv";
  const auto saved = impasto::spectral::SaveSpectralTable(out, table.value());
  if (!saved.ok()) {
    FUZZ_CHECK(saved.error().code == impasto::ErrorCode::kInvalidArgument &&
                   saved.error().message.find("cannot be written") != std::string::npos,
               "only unwritable names refuse: " + saved.error().ToString());
    return 0;
  }
  const auto again = impasto::spectral::LoadSpectralTable(out);
  FUZZ_CHECK(again.ok(), "saved table loads: " + (again.ok() ? "" : again.error().ToString()));
  FUZZ_CHECK(again->names() == table->names(), "round trip names");
  for (size_t k = 0; k < table->size(); ++k) {
    for (int i = 0; i < impasto::spectral::Spectrum::size(); ++i) {
      const double a = table->at(k)[i];
      const double b = again->at(k)[i];
      FUZZ_CHECK(std::abs(a - b) <= 1e-12 * std::max(1.0, std::abs(a)),
                 "round trip value of " + table->names()[k] + " at sample " + std::to_string(i));
    }
  }
  return 0;
}
