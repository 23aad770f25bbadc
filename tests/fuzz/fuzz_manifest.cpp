// Fuzzes imaging::ReadManifestStack, the project's stack manifest (docs/manifest.md), with the
// input as manifest.json and stand-in frames beside it (fake_images.h).
// Invariants beyond "no crash":
//   - a refusal names the manifest (with the JSON field, "…/manifest.json: frames[0].lamp")
//     or a file it refers to, in its folder;
//   - round trip: an accepted stack written with WriteStack reads back to the same lamps
//     (names, directions within 1e-12, positions, intensities), levels, geometry, encoding,
//     white/dark/mask presence and image sizes.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>

#include "fake_images.h"
#include "imaging/stack_io.h"

namespace {
using impasto::imaging::Stack;

void CheckSame(const Stack& a, const Stack& b) {
  FUZZ_CHECK(a.frames.size() == b.frames.size(), "frame count");
  for (size_t i = 0; i < a.frames.size(); ++i) {
    const auto& la = a.frames[i].lamp;
    const auto& lb = b.frames[i].lamp;
    const std::string what = "frames[" + std::to_string(i) + "]";
    FUZZ_CHECK(la.name == lb.name, what + " lamp name");
    FUZZ_CHECK((la.direction - lb.direction).norm() < 1e-12, what + " direction");
    FUZZ_CHECK(la.position_mm.has_value() == lb.position_mm.has_value() &&
                   (!la.position_mm || *la.position_mm == *lb.position_mm),
               what + " position");
    FUZZ_CHECK(la.rgb_intensity == lb.rgb_intensity, what + " intensity");
    FUZZ_CHECK(a.frames[i].image.SameShape(b.frames[i].image), what + " image shape");
  }
  FUZZ_CHECK(a.encoding == b.encoding && a.bit_depth == b.bit_depth, "encoding, bit depth");
  FUZZ_CHECK(a.black_level == b.black_level && a.white_level == b.white_level, "levels");
  FUZZ_CHECK(a.white_reflectance == b.white_reflectance, "white reflectance");
  FUZZ_CHECK(a.canvas_width_mm == b.canvas_width_mm && a.canvas_height_mm == b.canvas_height_mm &&
                 a.pixel_pitch_mm == b.pixel_pitch_mm &&
                 a.camera_distance_mm == b.camera_distance_mm,
             "geometry");
  FUZZ_CHECK(a.white.size() == b.white.size() && a.dark.has_value() == b.dark.has_value() &&
                 a.mask.has_value() == b.mask.has_value(),
             "white, dark, mask");
  FUZZ_CHECK(a.camera.has_value() == b.camera.has_value(), "camera");
  FUZZ_CHECK(a.illuminant.has_value() == b.illuminant.has_value() &&
                 (a.illuminant_name.empty() || a.illuminant_name == b.illuminant_name),
             "illuminant");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::filesystem::path dir = [] {
    const auto d = impasto::fuzz::FreshDir("manifest");
    impasto::fuzz::WriteFakeImages(d);
    return d;
  }();
  impasto::fuzz::WriteBytes(dir / "manifest.json",
                            std::string_view(reinterpret_cast<const char*>(data), size));
  const auto stack = impasto::imaging::ReadManifestStack(dir);
  if (!stack.ok()) {
    impasto::fuzz::CheckErrorInDir(stack.error(), dir);
    return 0;
  }
  const std::filesystem::path out = impasto::fuzz::FreshDir("manifest_out");
  const auto written = impasto::imaging::WriteStack(stack.value(), out);
  FUZZ_CHECK(written.ok(), "an accepted stack can be written: " +
                               (written.ok() ? "" : written.error().ToString()));
  const auto again = impasto::imaging::ReadManifestStack(out);
  FUZZ_CHECK(again.ok(), "a written stack reads back: " + (again.ok() ? "" : again.error().ToString()));
  CheckSame(stack.value(), again.value());
  return 0;
}
