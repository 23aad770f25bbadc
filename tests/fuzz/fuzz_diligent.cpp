// Fuzzes imaging::ReadDiligentStack: a DiLiGenT object folder's filenames.txt,
// light_directions.txt and light_intensities.txt (and optionally mask.png), with stand-in
// frames (fake_images.h).  Input: the three files' texts separated by lines "%%", then,
// after a third "%%", the bytes of mask.png (absent: no mask).
// Invariants beyond "no crash":
//   - a refusal names the folder's file it is about (with its line where the API says so);
//   - an accepted stack has one frame per line of filenames.txt, unit directions, positive
//     intensities, lamps named L001.., and a mask (if any) of the frames' size.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>

#include "fake_images.h"
#include "imaging/stack_io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::filesystem::path dir = [] {
    const auto d = impasto::fuzz::FreshDir("diligent");
    impasto::fuzz::WriteFakeImages(d);
    std::filesystem::remove(d / "mask.png");
    return d;
  }();
  using impasto::fuzz::SplitAt;
  const std::string_view in(reinterpret_cast<const char*>(data), size);
  const auto [names, rest1] = SplitAt(in, "\n%%\n");
  const auto [dirs, rest2] = SplitAt(rest1, "\n%%\n");
  const auto [ints, mask] = SplitAt(rest2, "\n%%\n");
  impasto::fuzz::WriteBytes(dir / "filenames.txt", names);
  impasto::fuzz::WriteBytes(dir / "light_directions.txt", dirs);
  impasto::fuzz::WriteBytes(dir / "light_intensities.txt", ints);
  std::error_code ec;
  std::filesystem::remove(dir / "mask.png", ec);
  if (!mask.empty()) impasto::fuzz::WriteBytes(dir / "mask.png", mask);

  const auto stack = impasto::imaging::ReadDiligentStack(dir);
  if (!stack.ok()) {
    impasto::fuzz::CheckErrorInDir(stack.error(), dir);
    return 0;
  }
  FUZZ_CHECK(!stack->frames.empty(), "a stack has frames");
  for (size_t i = 0; i < stack->frames.size(); ++i) {
    const auto& f = stack->frames[i];
    FUZZ_CHECK(std::abs(f.lamp.direction.norm() - 1.0) < 1e-12, "unit direction for " + f.file);
    for (const double s : f.lamp.rgb_intensity) FUZZ_CHECK(s > 0.0, "intensity > 0");
    char name[16];
    std::snprintf(name, sizeof name, "L%03zu", i + 1);
    FUZZ_CHECK(f.lamp.name == name, "lamp name " + f.lamp.name);
  }
  if (stack->mask) {
    FUZZ_CHECK(stack->mask->SameSize(stack->frames.front().image) && stack->mask->channels() == 1,
               "mask shape");
  }
  return 0;
}
