// Fuzzes archive::internal::DecodeHeader, which reads an archive EXR's "impasto:" header
// attributes into an Archive (pixels aside).  The attributes are built from the input so
// their values (JSON texts, numbers, strings) are what mutates: the input is up to 13
// segments separated by lines "%%", one per attribute in kAttrs' order; a segment "~" leaves
// the attribute out, "f:<x>" / "i:<n>" stores a float / int instead of the usual type.
// Invariants beyond "no crash":
//   - a refusal names the file and the attribute ("painting.exr: impasto:basis");
//   - round trip: an accepted header encoded again (EncodeHeader) decodes to the same
//     Archive fields, exactly (numbers travel as round-trip JSON or as doubles).
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <vector>

#include "archive/archive_header.h"
#include "fuzz_util.h"

namespace {
namespace ai = impasto::archive::internal;
constexpr const char* kFile = "painting.exr";

enum Kind { kString, kInt, kDouble };
struct Attr {
  std::string_view name;
  Kind kind;
};
constexpr Attr kAttrs[] = {
    {ai::kAttrFormat, kString},        {ai::kAttrVersion, kInt},
    {ai::kAttrBasisWavelengths, kString}, {ai::kAttrBasis, kString},
    {ai::kAttrBasisSource, kString},   {ai::kAttrCamera, kString},
    {ai::kAttrIlluminant, kString},    {ai::kAttrIlluminantSpd, kString},
    {ai::kAttrSpecular, kString},      {ai::kAttrCanvasWidth, kDouble},
    {ai::kAttrCanvasHeight, kDouble},  {ai::kAttrCalibration, kString},
    {ai::kAttrEstimator, kString}};

void Set(OIIO::ImageSpec& spec, const Attr& a, const std::string& v) {
  if (v == "~") return;
  if (v.rfind("f:", 0) == 0) {
    spec.attribute(a.name, static_cast<float>(std::strtod(v.c_str() + 2, nullptr)));
  } else if (v.rfind("i:", 0) == 0 || a.kind == kInt) {
    spec.attribute(a.name, static_cast<int>(std::strtol(v.c_str() + (v[0] == 'i' ? 2 : 0), nullptr, 10)));
  } else if (a.kind == kDouble) {
    const double d = std::strtod(v.c_str(), nullptr);
    spec.attribute(a.name, OIIO::TypeDesc::DOUBLE, &d);
  } else {
    spec.attribute(a.name, v);
  }
}

void CheckSame(const impasto::archive::Archive& a, const impasto::archive::Archive& b) {
  FUZZ_CHECK(a.format_version == b.format_version, "format_version");
  for (size_t k = 0; k < 3; ++k) {
    for (int i = 0; i < impasto::spectral::Spectrum::size(); ++i) {
      FUZZ_CHECK(a.basis[k][i] == b.basis[k][i], "basis value");
    }
  }
  for (int i = 0; i < impasto::spectral::Spectrum::size(); ++i) {
    FUZZ_CHECK(a.capture_illuminant_spd[i] == b.capture_illuminant_spd[i], "illuminant SPD");
  }
  FUZZ_CHECK(a.basis_source == b.basis_source && a.camera == b.camera &&
                 a.capture_illuminant == b.capture_illuminant &&
                 a.calibration_version == b.calibration_version &&
                 a.estimator_json == b.estimator_json,
             "string attributes");
  FUZZ_CHECK(a.specular.present == b.specular.present && a.specular.gamma_rad == b.specular.gamma_rad &&
                 a.specular.beta == b.specular.beta &&
                 a.specular.refractive_index == b.specular.refractive_index &&
                 a.specular.reason == b.specular.reason,
             "specular lobe");
  FUZZ_CHECK(a.canvas_width_mm == b.canvas_width_mm && a.canvas_height_mm == b.canvas_height_mm,
             "canvas size");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::string_view rest(reinterpret_cast<const char*>(data), size);
  OIIO::ImageSpec spec(4, 4, 3, OIIO::TypeDesc::FLOAT);
  for (const Attr& a : kAttrs) {
    if (rest.empty()) break;
    const auto [value, tail] = impasto::fuzz::SplitAt(rest, "\n%%\n");
    Set(spec, a, std::string(value));
    rest = tail;
  }
  impasto::archive::Archive archive;
  const auto st = ai::DecodeHeader(spec, kFile, archive);
  if (!st.ok()) {
    impasto::fuzz::CheckErrorNames(st.error(), std::string(kFile) + ": impasto:");
    return 0;
  }
  OIIO::ImageSpec again(4, 4, 3, OIIO::TypeDesc::FLOAT);
  ai::EncodeHeader(archive, again);
  impasto::archive::Archive back;
  const auto st2 = ai::DecodeHeader(again, kFile, back);
  FUZZ_CHECK(st2.ok(), "re-encoded header decodes: " + (st2.ok() ? "" : st2.error().ToString()));
  CheckSame(archive, back);
  return 0;
}
