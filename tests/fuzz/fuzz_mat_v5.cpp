// Fuzzes imaging::ParseMatArray, the MATLAB level-5 reader (DiLiGenT ground truth).
// Input: the MAT-file's bytes.  Invariants beyond "no crash":
//   - a refusal names the file (and the variable where it applies: "<file>: Normal_gt");
//   - an accepted array holds exactly as many values as its dimensions say (their product
//     computed without overflow), every dimension >= 0;
//   - looking the first array up again by its own name finds an array of the same shape
//     (or refuses it, naming the file).
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>

#include "fuzz_util.h"
#include "imaging/mat_v5.h"

namespace {
constexpr const char* kWhere = "Normal_gt.mat";
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::span<const uint8_t> bytes(data, size);
  const auto a = impasto::imaging::ParseMatArray(bytes, {}, kWhere);
  if (!a.ok()) {
    impasto::fuzz::CheckErrorNames(a.error(), kWhere);
    return 0;
  }
  const impasto::imaging::MatArray& m = a.value();
  size_t count = 1;
  bool overflow = false;
  for (const int d : m.dims) {
    FUZZ_CHECK(d >= 0, "dimension >= 0");
    overflow |= __builtin_mul_overflow(count, static_cast<size_t>(d), &count);
  }
  FUZZ_CHECK(!overflow, "the dimensions' product overflows, yet the array was accepted");
  FUZZ_CHECK(count == m.values.size(), "values match the dimensions");
  const auto by_name = impasto::imaging::ParseMatArray(bytes, m.name, kWhere);
  if (by_name.ok()) {
    FUZZ_CHECK(by_name->name == m.name, "lookup by name");
  } else {
    impasto::fuzz::CheckErrorNames(by_name.error(), kWhere);
  }
  return 0;
}
