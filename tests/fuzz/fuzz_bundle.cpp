// Fuzzes calib::LoadBundle, the calibration bundle loader, with the input as bundle.json in
// a version directory that also holds stand-in white/dark frames and small camera and
// illuminant CSVs.  The manifest is content-addressed (its version_id is a SHA-256 of its
// content, each file's checksum is listed), which random bytes never satisfy; so a
// "version_id" or a checksum in "files" whose value is "auto" is replaced by the right one
// before loading, and the fuzzer reaches the fields behind those checks.
// Invariants beyond "no crash":
//   - a refusal names bundle.json (with the field where the loader says "field") or a file
//     of the version directory;
//   - an accepted bundle has a white frame for every lamp or for none.
#include <cstddef>
#include <cstdint>
#include <string>

#include <nlohmann/json.hpp>

#include "calib/bundle.h"
#include "fake_images.h"
#include "spectral/csv.h"
#include "spectral/sha256.h"

namespace {
namespace fs = std::filesystem;
using nlohmann::json;

std::string SpectraCsv(int columns) {
  std::string t = columns == 3 ? "wavelength_nm,r,g,b\n" : "wavelength_nm,spd\n";
  for (int w = 400; w <= 700; w += 50) {
    t += std::to_string(w);
    for (int c = 0; c < columns; ++c) t += "," + std::to_string(0.2 + 0.1 * c);
    t += "\n";
  }
  return t;
}

// The loader's own rule (bundle.cpp VersionId): SHA-256 of the manifest without version_id
// and created_utc, keys sorted, first 16 hex digits.
std::string VersionId(json m) {
  m.erase("version_id");
  m.erase("created_utc");
  return impasto::spectral::Sha256Hex(m.dump()).substr(0, 16);
}

std::string FixUp(const std::string& text, const fs::path& dir) {
  json m = json::parse(text, nullptr, false);
  if (m.is_discarded() || !m.is_object()) return text;
  if (m.contains("files") && m["files"].is_object()) {
    for (auto& [name, sum] : m["files"].items()) {
      if (sum != "auto") continue;
      const auto bytes = impasto::spectral::ReadFileBytes(dir / name);
      if (bytes.ok()) sum = impasto::spectral::Sha256Hex(*bytes);
    }
  }
  if (m.contains("version_id") && m["version_id"] == "auto") m["version_id"] = VersionId(m);
  return m.dump(-1, ' ', false, json::error_handler_t::replace);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const fs::path dir = [] {
    const fs::path d = impasto::fuzz::FreshDir("bundle");
    impasto::fuzz::WriteFakeImages(d);
    for (const char* name : {"white_TOP.exr", "white_LEFT.exr", "dark.exr"}) {
      impasto::fuzz::WriteBytes(d / name, "FAKEIMG 4 3 3 f32\n");
    }
    impasto::fuzz::WriteBytes(d / "camera.csv", SpectraCsv(3));
    impasto::fuzz::WriteBytes(d / "illuminant.csv", SpectraCsv(1));
    return d;
  }();
  const std::string text = FixUp(std::string(reinterpret_cast<const char*>(data), size), dir);
  impasto::fuzz::WriteBytes(dir / "bundle.json", text);
  const auto bundle = impasto::calib::LoadBundle(dir);
  if (!bundle.ok()) {
    impasto::fuzz::CheckErrorInDir(bundle.error(), dir);
    return 0;
  }
  FUZZ_CHECK(bundle->white.empty() || bundle->white.size() == bundle->lamps.size(),
             "a white frame per lamp or none");
  FUZZ_CHECK(bundle->format_version >= 1 && bundle->format_version <= impasto::calib::kBundleFormatVersion,
             "format version");
  return 0;
}
