// The calibration bundle: one versioned directory holding everything a capture needs to be
// interpreted — lamp directions and positions, white and dark frames, linearity, camera
// sensitivities, illuminant SPD, reflectance basis and the illuminance at the painting per
// lamp (for the light-dose ledger).  The daemon and `impasto reconstruct --calibration` load
// it; archives record its version_id (archive.h: calibration_version).
//
// On disk, under a bundle root:
//   <root>/<version_id>/bundle.json   manifest: format, format_version, version_id, lamps,
//                                      levels, geometry, and the SHA-256 of every file
//   <root>/<version_id>/lights.json, lights.lp, white_<lamp>.exr, dark.exr, linearity.json,
//                                      camera.csv, illuminant.csv, basis.csv (+ .json)
//   <root>/current -> <version_id>     symlink, replaced atomically
// The version_id is derived from the content (the first 16 hex digits of the SHA-256 of the
// manifest's content fields and file checksums), so a changed calibration gets a new version
// and an unchanged one keeps it.  A version directory is assembled under a temporary name and
// renamed into place: a reader never sees half a bundle, and old versions stay for the
// archives that name them.
#pragma once

#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "common/result.h"
#include "imaging/image.h"
#include "imaging/stack.h"
#include "spectral/library.h"
#include "spectral/spectrum.h"

namespace impasto::calib {

inline constexpr int kBundleFormatVersion = 1;

struct BundleLamp {
  std::string name;
  Eigen::Vector3d direction{0.0, 0.0, 1.0};  // canvas frame, at the canvas centre
  std::optional<Eigen::Vector3d> position_mm;
  std::optional<double> illuminance_lux;     // at the canvas centre
  std::string illuminance_source;            // how the figure was obtained
};

struct Bundle {
  std::filesystem::path dir;  // the version directory it was read from
  int format_version = kBundleFormatVersion;
  std::string version_id;
  std::string created_utc;
  std::vector<BundleLamp> lamps;
  double pixel_pitch_mm = 0.0;
  double camera_distance_mm = 0.0;  // 0 = orthographic
  std::vector<imaging::ImageF> white;  // per lamp (lamps' order), code values; or empty
  std::optional<imaging::ImageF> dark;
  std::optional<double> white_level;  // clipping threshold from calibrate linearity
  std::optional<double> black_level;
  double white_reflectance = 1.0;
  std::optional<spectral::CameraSensitivities> camera;
  std::optional<spectral::Spectrum> illuminant;
  std::string illuminant_name;
  // The reflectance basis as a file (estimator::LoadBasisCsv reads it); empty when none.
  std::filesystem::path basis_csv;
};

// What `impasto calibrate bundle` assembles.  Only the light file is required.
struct BundleInputs {
  std::filesystem::path lights_json;     // from calibrate lights
  std::filesystem::path white_dir;       // from calibrate white (white.json + EXRs)
  std::filesystem::path linearity_json;  // from calibrate linearity
  std::string camera;                    // LoadCamera name or CSV path
  std::string illuminant;                // LoadIlluminant name or CSV path
  std::filesystem::path basis_csv;       // estimator basis CSV (its .json sidecar comes along)
  // Illuminance at the painting per lamp, for the light-dose ledger.  Either entered (a lux
  // meter reading at the canvas centre, per lamp) or derived from the white board:
  // E = lux_per_code × (board level at the centre, dark-subtracted) / white_reflectance,
  // with the constant measured once for the booth's exposure.  Entered figures win.
  std::map<std::string, double> lux;
  double lux_per_code = 0.0;
  double white_reflectance = 1.0;
};

struct WrittenBundle {
  std::string version_id;
  std::filesystem::path dir;
  bool unchanged = false;  // the same content was already there under this version
};

// Writes a new version under `root` and points `root/current` at it.
Result<WrittenBundle> WriteBundle(const BundleInputs& inputs, const std::filesystem::path& root);

// Loads a version directory, or `root/current` when given a root.  Verifies the format
// version, every file's checksum and the version_id; errors name the file or field.
Result<Bundle> LoadBundle(const std::filesystem::path& dir_or_root);

// Applies a bundle to a stack read from disk: lamp directions and positions (matched by lamp
// name; by order when the stack's names are not the bundle's and the counts agree), white and
// dark frames, the linearity threshold as white_level and the black level, camera,
// illuminant and geometry.  Errors name the frame whose lamp is missing or whose size differs.
Status ApplyBundle(const Bundle& bundle, imaging::Stack* stack);

// The white frame ApplyBundle gives a stack for bundle lamp `lamp`: the board with the
// bundle's dark added back (calibrate white stores it dark-subtracted, the estimator
// subtracts the capture's dark itself), rounded and clamped to 16-bit codes.  One lamp at a
// time, so a capture can convert each lamp's board as that lamp's frame arrives.  Errors name
// the lamp: out of range, or a bundle without white frames.
Result<imaging::ImageU16> StackWhiteFrame(const Bundle& bundle, size_t lamp);

// ApplyBundle for a stack whose white frames were already converted (StackWhiteFrame of each
// frame's lamp, in the frames' order): they are checked against the frames and moved in, not
// converted again; everything else is ApplyBundle's.  `bundle.white` may already be released
// (empty) then.  `dark`, when given, is the capture's own dark frame: it becomes the stack's
// instead of the bundle's, which is then not converted.  Empty `white` and no `dark`: plain
// ApplyBundle.
Status ApplyBundle(const Bundle& bundle, imaging::Stack* stack, std::vector<imaging::ImageU16> white,
                   std::optional<imaging::ImageU16> dark = std::nullopt);

}  // namespace impasto::calib
