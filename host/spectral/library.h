// The project's standard spectral data, by name, from calibration/data (CalibrationDataDir()).
// Each loader reads its file once per call; callers keep the result (immutable values).
#pragma once

#include <array>
#include <string>
#include <string_view>
#include <vector>

#include "common/result.h"
#include "spectral/spectrum.h"
#include "spectral/table.h"

namespace impasto::spectral {

enum class Observer { kCie1931_2deg, kCie1964_10deg };

// Colour-matching functions x̄, ȳ, z̄ on the canonical grid.
struct Cmfs {
  Spectrum x, y, z;
};
Result<Cmfs> LoadObserver(Observer observer = Observer::kCie1931_2deg);

// Relative SPD by name: "A", "D50", "D65", "FL1".."FL12", "LED-B1".."LED-B5", "LED-BH1",
// "LED-RGB1", "LED-V1", "LED-V2" (CIE 15:2018 LED series), "E" (equal energy), or a path to a
// CSV file (wavelength_nm + one column).  Unknown names are an error listing what exists.
Result<Spectrum> LoadIlluminant(std::string_view name_or_path);
std::vector<std::string> IlluminantNames();

// A camera's RGB spectral sensitivities R_i(λ) (METHOD.md eq. 1), relative.
struct CameraSensitivities {
  std::string name;  // e.g. "Canon EOS 5D Mark II"
  std::array<Spectrum, 3> rgb;
};
// By name as listed by CameraNames() (case-insensitive), or a CSV path
// (wavelength_nm,r,g,b).
Result<CameraSensitivities> LoadCamera(std::string_view name_or_path);
std::vector<std::string> CameraNames();
// The camera the booth assumes when a stack names none.
inline constexpr std::string_view kDefaultCamera = "Canon EOS 5D Mark II";

// Reflectance sets: "colorchecker" (N Ohta, 24 patches), "cie2017" (99 CIE 2017 colour
// evaluation samples), "rawtoaces190" (RAW-to-ACES training spectra), or a CSV path.
Result<SpectralTable> LoadReflectanceSet(std::string_view name_or_path);

}  // namespace impasto::spectral
