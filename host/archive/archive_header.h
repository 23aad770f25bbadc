// The archive's EXR header attributes: names, and how Archive fields map onto them
// (docs/archive-format.md is the user-facing description of the same table).
// Internal to impasto_archive; OIIO types stay inside this library.
#pragma once

#include <OpenImageIO/imageio.h>

#include <filesystem>
#include <string_view>

#include "archive/archive.h"
#include "common/result.h"

namespace impasto::archive::internal {

// Attribute names.  The "impasto:" prefix keeps them apart from OpenEXR's own attributes and
// marks a file as ours: an EXR without kAttrFormat is "foreign".
inline constexpr std::string_view kAttrFormat = "impasto:format";  // must equal kFormatName
inline constexpr std::string_view kFormatName = "impasto-archive";
inline constexpr std::string_view kAttrVersion = "impasto:format_version";
inline constexpr std::string_view kAttrBasisWavelengths = "impasto:basis_wavelengths_nm";
inline constexpr std::string_view kAttrBasis = "impasto:basis";
inline constexpr std::string_view kAttrBasisSource = "impasto:basis_source";
inline constexpr std::string_view kAttrCamera = "impasto:camera";
inline constexpr std::string_view kAttrIlluminant = "impasto:capture_illuminant";
inline constexpr std::string_view kAttrIlluminantSpd = "impasto:capture_illuminant_spd";
inline constexpr std::string_view kAttrSpecular = "impasto:specular";
inline constexpr std::string_view kAttrCanvasWidth = "impasto:canvas_width_mm";
inline constexpr std::string_view kAttrCanvasHeight = "impasto:canvas_height_mm";
inline constexpr std::string_view kAttrCalibration = "impasto:calibration_version";
inline constexpr std::string_view kAttrEstimator = "impasto:estimator";

// Puts every global field of `archive` into `spec` as attributes.
void EncodeHeader(const Archive& archive, OIIO::ImageSpec& spec);

// Reads them back into `archive` (pixels untouched), validating each; errors name the file
// and the attribute ("<file>: impasto:basis").  A version newer than kFormatVersion is
// kUnsupported; a file without kAttrFormat is kParse ("not an Impasto archive").
Status DecodeHeader(const OIIO::ImageSpec& spec, const std::filesystem::path& path,
                    Archive& archive);

}  // namespace impasto::archive::internal
