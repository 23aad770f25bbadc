// Fuzzes calib::ParseLp, the RTI light-position (.lp) reader of the calibration tools.
// Invariants beyond "no crash":
//   - a refusal names the file, and the line ("lights.lp:3") unless it is about the whole
//     file (empty, fewer lines than the count);
//   - accepted entries have a non-empty name and a unit direction (within 1e-12);
//   - round trip: LpText of the entries parses to the same names and directions within
//     2e-6 (LpText writes 6 decimals, and the reader normalises again).
#include <cstddef>
#include <cstdint>
#include <string>

#include "calib/lp_file.h"
#include "fuzz_util.h"

namespace {
constexpr const char* kWhere = "lights.lp";
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  const auto entries = impasto::calib::ParseLp(text, kWhere);
  if (!entries.ok()) {
    impasto::fuzz::CheckErrorNames(entries.error(), kWhere);
    return 0;
  }
  for (const auto& e : entries.value()) {
    FUZZ_CHECK(!e.file.empty(), "entry has a file name");
    FUZZ_CHECK(std::abs(e.direction.norm() - 1.0) < 1e-12, "unit direction");
  }
  const auto again = impasto::calib::ParseLp(impasto::calib::LpText(entries.value()), kWhere);
  FUZZ_CHECK(again.ok(), "LpText output parses: " + (again.ok() ? "" : again.error().ToString()));
  FUZZ_CHECK(again->size() == entries->size(), "round trip count");
  for (size_t i = 0; i < again->size(); ++i) {
    FUZZ_CHECK((*again)[i].file == (*entries)[i].file, "round trip name " + (*entries)[i].file);
    FUZZ_CHECK(((*again)[i].direction - (*entries)[i].direction).norm() < 2e-6,
               "round trip direction of " + (*entries)[i].file);
  }
  return 0;
}
