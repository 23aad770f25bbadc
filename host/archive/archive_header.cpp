#include "archive/archive_header.h"

#include <cmath>
#include <string>

#include <nlohmann/json.hpp>

#include "spectral/grid.h"

namespace impasto::archive::internal {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

// Numbers travel as JSON text: OpenEXR has no attribute type for a 61×3 table of doubles,
// and nlohmann::json prints doubles with round-trip precision, so values come back exactly.
json SpectrumJson(const spectral::Spectrum& s) {
  json a = json::array();
  for (int i = 0; i < spectral::Spectrum::size(); ++i) a.push_back(s[i]);
  return a;
}

Error FieldError(ErrorCode code, const fs::path& path, std::string_view attr,
                 const std::string& message) {
  return MakeError(code, message, path.string() + ": " + std::string(attr));
}

Result<json> ParseJsonAttr(const OIIO::ImageSpec& spec, const fs::path& path,
                           std::string_view attr, bool required) {
  const OIIO::ParamValue* p = spec.find_attribute(attr, OIIO::TypeDesc::STRING);
  if (p == nullptr) {
    if (required) return FieldError(ErrorCode::kParse, path, attr, "attribute missing");
    return json();
  }
  const std::string text = spec.get_string_attribute(attr);
  json j = json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return FieldError(ErrorCode::kParse, path, attr, "not valid JSON");
  return j;
}

Result<spectral::Spectrum> SpectrumFromJson(const json& j, const fs::path& path,
                                            std::string_view attr, const std::string& what) {
  if (!j.is_array() || j.size() != static_cast<size_t>(spectral::kNumSamples)) {
    return FieldError(ErrorCode::kParse, path, attr,
                      what + ": expected an array of " + std::to_string(spectral::kNumSamples) +
                          " numbers (400-700 nm / 5 nm)");
  }
  spectral::Spectrum s;
  for (int i = 0; i < spectral::kNumSamples; ++i) {
    const json& v = j[static_cast<size_t>(i)];
    if (!v.is_number() || !std::isfinite(v.get<double>())) {
      return FieldError(ErrorCode::kParse, path, attr,
                        what + "[" + std::to_string(i) + "] is not a finite number");
    }
    s[i] = v.get<double>();
  }
  return s;
}

std::string StringAttr(const OIIO::ImageSpec& spec, std::string_view attr) {
  return spec.get_string_attribute(attr, "");
}

Result<double> DoubleAttr(const OIIO::ImageSpec& spec, const fs::path& path,
                          std::string_view attr) {
  const OIIO::ParamValue* p = spec.find_attribute(attr);
  if (p == nullptr) return 0.0;  // optional: 0 = unknown
  double v = std::nan("");
  if (p->type() == OIIO::TypeDesc::DOUBLE) {
    v = *static_cast<const double*>(p->data());
  } else if (p->type() == OIIO::TypeDesc::FLOAT) {
    v = *static_cast<const float*>(p->data());
  }
  if (!std::isfinite(v) || v < 0.0) {
    return FieldError(ErrorCode::kParse, path, attr, "must be a finite number ≥ 0");
  }
  return v;
}

}  // namespace

void EncodeHeader(const Archive& archive, OIIO::ImageSpec& spec) {
  spec.attribute(kAttrFormat, kFormatName);
  spec.attribute(kAttrVersion, archive.format_version);
  json wl = json::array();
  for (int i = 0; i < spectral::kNumSamples; ++i) wl.push_back(spectral::kCanonicalGrid.WavelengthNm(i));
  spec.attribute(kAttrBasisWavelengths, wl.dump());
  json basis = json::array();
  for (const auto& s : archive.basis) basis.push_back(SpectrumJson(s));
  spec.attribute(kAttrBasis, basis.dump());
  spec.attribute(kAttrBasisSource, archive.basis_source);
  spec.attribute(kAttrCamera, archive.camera);
  spec.attribute(kAttrIlluminant, archive.capture_illuminant);
  spec.attribute(kAttrIlluminantSpd, SpectrumJson(archive.capture_illuminant_spd).dump());
  const json specular = {
      {"present", archive.specular.present},
      {"gamma_rad", archive.specular.gamma_rad},
      {"beta", archive.specular.beta},
      {"refractive_index", archive.specular.refractive_index},
      {"reason", archive.specular.reason},
  };
  spec.attribute(kAttrSpecular, specular.dump());
  spec.attribute(kAttrCanvasWidth, OIIO::TypeDesc::DOUBLE, &archive.canvas_width_mm);
  spec.attribute(kAttrCanvasHeight, OIIO::TypeDesc::DOUBLE, &archive.canvas_height_mm);
  spec.attribute(kAttrCalibration, archive.calibration_version);
  spec.attribute(kAttrEstimator, archive.estimator_json);
}

Status DecodeHeader(const OIIO::ImageSpec& spec, const fs::path& path, Archive& archive) {
  if (StringAttr(spec, kAttrFormat) != kFormatName) {
    return FieldError(ErrorCode::kParse, path, kAttrFormat,
                      "not an Impasto archive (an OpenEXR file without the '" +
                          std::string(kAttrFormat) + " = " + std::string(kFormatName) +
                          "' attribute)");
  }
  const OIIO::ParamValue* version = spec.find_attribute(kAttrVersion, OIIO::TypeDesc::INT);
  if (version == nullptr) {
    return FieldError(ErrorCode::kParse, path, kAttrVersion, "attribute missing or not an int");
  }
  archive.format_version = spec.get_int_attribute(kAttrVersion);
  if (archive.format_version > kFormatVersion) {
    return FieldError(ErrorCode::kUnsupported, path, kAttrVersion,
                      "archive format version " + std::to_string(archive.format_version) +
                          " is newer than this build reads (" + std::to_string(kFormatVersion) +
                          "); update the software");
  }
  if (archive.format_version < 1) {
    return FieldError(ErrorCode::kParse, path, kAttrVersion,
                      "invalid format version " + std::to_string(archive.format_version));
  }

  IMPASTO_ASSIGN_OR_RETURN(const json wl, ParseJsonAttr(spec, path, kAttrBasisWavelengths, true));
  IMPASTO_ASSIGN_OR_RETURN(const spectral::Spectrum grid,
                           SpectrumFromJson(wl, path, kAttrBasisWavelengths, "wavelengths"));
  for (int i = 0; i < spectral::kNumSamples; ++i) {
    // The grid is written from integers × 5 nm, so it reads back exactly; 1e-9 nm allows
    // for a writer that printed fewer digits.
    if (std::abs(grid[i] - spectral::kCanonicalGrid.WavelengthNm(i)) > 1e-9) {
      return FieldError(ErrorCode::kUnsupported, path, kAttrBasisWavelengths,
                        "basis is not on the canonical 400-700 nm / 5 nm grid (sample " +
                            std::to_string(i) + " is " + std::to_string(grid[i]) + " nm)");
    }
  }
  IMPASTO_ASSIGN_OR_RETURN(const json basis, ParseJsonAttr(spec, path, kAttrBasis, true));
  if (!basis.is_array() || basis.size() != 3) {
    return FieldError(ErrorCode::kParse, path, kAttrBasis, "expected 3 basis spectra");
  }
  for (size_t k = 0; k < 3; ++k) {
    IMPASTO_ASSIGN_OR_RETURN(archive.basis[k],
                             SpectrumFromJson(basis[k], path, kAttrBasis,
                                              "basis " + std::to_string(k)));
  }
  archive.basis_source = StringAttr(spec, kAttrBasisSource);
  archive.camera = StringAttr(spec, kAttrCamera);
  archive.capture_illuminant = StringAttr(spec, kAttrIlluminant);
  IMPASTO_ASSIGN_OR_RETURN(const json spd, ParseJsonAttr(spec, path, kAttrIlluminantSpd, true));
  IMPASTO_ASSIGN_OR_RETURN(archive.capture_illuminant_spd,
                           SpectrumFromJson(spd, path, kAttrIlluminantSpd, "illuminant SPD"));

  IMPASTO_ASSIGN_OR_RETURN(const json sp, ParseJsonAttr(spec, path, kAttrSpecular, true));
  const bool shape_ok = sp.is_object() && sp.contains("present") && sp["present"].is_boolean() &&
                        sp.contains("gamma_rad") && sp["gamma_rad"].is_number() &&
                        sp.contains("beta") && sp["beta"].is_number() &&
                        sp.contains("refractive_index") && sp["refractive_index"].is_number() &&
                        sp.contains("reason") && sp["reason"].is_string();
  if (!shape_ok) {
    return FieldError(ErrorCode::kParse, path, kAttrSpecular,
                      "expected {present, gamma_rad, beta, refractive_index, reason}");
  }
  archive.specular.present = sp["present"].get<bool>();
  archive.specular.gamma_rad = sp["gamma_rad"].get<double>();
  archive.specular.beta = sp["beta"].get<double>();
  archive.specular.refractive_index = sp["refractive_index"].get<double>();
  archive.specular.reason = sp["reason"].get<std::string>();
  const SpecularLobe& lobe = archive.specular;
  // γ, β ≥ 0 and n ≥ 1 are what eqs (10)-(12) make physical sense of.
  if (!std::isfinite(lobe.gamma_rad) || !std::isfinite(lobe.beta) ||
      !std::isfinite(lobe.refractive_index) || lobe.gamma_rad < 0.0 || lobe.beta < 0.0 ||
      lobe.refractive_index < 1.0 || (lobe.present && lobe.gamma_rad <= 0.0)) {
    return FieldError(ErrorCode::kOutOfRange, path, kAttrSpecular,
                      "gamma_rad and beta must be finite and >= 0 (gamma_rad > 0 when present), "
                      "refractive_index >= 1");
  }

  IMPASTO_ASSIGN_OR_RETURN(archive.canvas_width_mm, DoubleAttr(spec, path, kAttrCanvasWidth));
  IMPASTO_ASSIGN_OR_RETURN(archive.canvas_height_mm, DoubleAttr(spec, path, kAttrCanvasHeight));
  archive.calibration_version = StringAttr(spec, kAttrCalibration);
  archive.estimator_json = StringAttr(spec, kAttrEstimator);
  if (!archive.estimator_json.empty() &&
      json::parse(archive.estimator_json, nullptr, false).is_discarded()) {
    return FieldError(ErrorCode::kParse, path, kAttrEstimator, "not valid JSON");
  }
  return OkStatus();
}

}  // namespace impasto::archive::internal
