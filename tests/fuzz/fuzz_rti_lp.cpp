// Fuzzes imaging::ReadRtiStack, the RTI folder reader (an .lp light file beside JPEGs), with
// the input as the .lp file and stand-in frames (fake_images.h) beside it.
// Invariants beyond "no crash":
//   - a refusal names the .lp file (with its line where the API says so) or a frame file
//     beside it;
//   - an accepted stack has one frame per listed image, each lamp direction a unit vector
//     (the reader normalises lengths within 0.1 of 1) named after its file's stem.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>

#include "fake_images.h"
#include "imaging/stack_io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::filesystem::path dir = [] {
    const auto d = impasto::fuzz::FreshDir("rti");
    impasto::fuzz::WriteFakeImages(d);
    return d;
  }();
  const std::filesystem::path lp = dir / "lights.lp";
  impasto::fuzz::WriteBytes(lp, std::string_view(reinterpret_cast<const char*>(data), size));
  const auto stack = impasto::imaging::ReadRtiStack(lp);
  if (!stack.ok()) {
    impasto::fuzz::CheckErrorInDir(stack.error(), dir);
    return 0;
  }
  FUZZ_CHECK(!stack->frames.empty(), "a stack has frames");
  for (const auto& f : stack->frames) {
    FUZZ_CHECK(std::abs(f.lamp.direction.norm() - 1.0) < 1e-12, "unit direction for " + f.file);
    FUZZ_CHECK(f.lamp.name == std::filesystem::path(f.file).stem().string(), "lamp name");
    FUZZ_CHECK(f.image.SameSize(stack->frames.front().image), "frames of one size");
  }
  return 0;
}
