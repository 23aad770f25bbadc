// Reading a simulation's ground truth (truth/ of a simulated stack, docs/simulator.md), for
// `impasto evaluate` and tests: normals, per-pixel reflectance spectra (region map +
// palette, or basis coefficients), the varnish parameters and the lamps actually used.
#pragma once

#include <array>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "common/result.h"
#include "imaging/image.h"
#include "imaging/stack.h"
#include "spectral/spectrum.h"

namespace impasto::sim {

struct Truth {
  std::string scene;  // "default", "sphere", "white", "linearity"
  uint64_t seed = 0;
  int width = 0;
  int height = 0;
  double pixel_pitch_mm = 0.0;
  double gamma_rad = 0.0;
  double beta = 0.0;
  double refractive_index = 0.0;
  std::string illuminant;
  std::string camera;
  std::vector<imaging::Lamp> lamps;
  std::vector<double> lamp_intensities;

  // Painting scenes only (empty otherwise).
  imaging::ImageF normals;                 // 3 channels, unit
  imaging::Image<uint16_t> regions;        // 1 channel, index into region_spectra
  std::vector<std::string> region_names;
  std::vector<spectral::Spectrum> region_spectra;
  std::optional<imaging::ImageF> coefficients;          // 3 channels, with a basis
  std::optional<std::array<spectral::Spectrum, 3>> basis;

  std::vector<std::filesystem::path> clean_frames;  // absolute paths of the noise-free frames
  std::string json_text;                            // truth.json as written

  bool has_painting() const { return !normals.empty(); }
  Eigen::Vector3d NormalAt(int x, int y) const {
    return {normals.at(x, y, 0), normals.at(x, y, 1), normals.at(x, y, 2)};
  }
  const spectral::Spectrum& SpectrumAt(int x, int y) const {
    return region_spectra[regions.at(x, y)];
  }
};

// `dir`: the stack directory (containing truth/) or the truth directory itself.  Errors name
// the file and field that is missing or malformed.
Result<Truth> ReadTruth(const std::filesystem::path& dir);

}  // namespace impasto::sim
