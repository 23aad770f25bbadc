// The simulator's entry point: a scene in, a capture stack plus its ground truth out.
// Physics (METHOD.md eqs 1 and 10): the camera value of channel i under lamp j is
//   ρ_i = k · (r_c/r)² · I_j · [cos θ_l ∫E S R_i dλ + β D F G / cos θ_v · ∫E R_i dλ]
//         + ambient,
// with D, F, G from render/reflection.h (the one implementation of eqs 11–13), r the
// distance to a point lamp (r_c at the canvas centre), and k the exposure in electrons.
#pragma once

#include <array>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "common/result.h"
#include "imaging/stack.h"
#include "sim/painting.h"
#include "sim/scene.h"
#include "sim/rng.h"
#include "sim/sensor.h"
#include "spectral/library.h"
#include "spectral/spectrum.h"

namespace impasto::sim {

// Everything the scene names, loaded: spectra, camera, palette (per region), lamps.
struct SimInputs {
  spectral::CameraSensitivities camera;
  spectral::Spectrum illuminant;
  std::string illuminant_name;
  spectral::Spectrum ambient_illuminant;
  std::string palette_name;
  // One paint per region of DefaultRegions() (after basis projection when a basis is given).
  std::vector<std::string> paint_names;
  std::vector<spectral::Spectrum> paints;
  std::optional<std::array<spectral::Spectrum, 3>> basis;
  std::vector<Eigen::Vector3d> coefficients;  // per region, when a basis is given
  ResolvedLamps lamps;
};
Result<SimInputs> LoadInputs(const SceneConfig& config);

// Least-squares projection of `s` onto the span of `basis` (normal equations solved by a
// rank-revealing QR); returns the coefficients.  Errors when the basis is rank-deficient.
Result<Eigen::Vector3d> ProjectOntoBasis(const spectral::Spectrum& s,
                                         const std::array<spectral::Spectrum, 3>& basis);

struct Simulation {
  SceneConfig config;
  SimInputs inputs;
  imaging::Stack stack;
  std::optional<Painting> painting;        // the default scene
  std::vector<imaging::ImageF> clean;      // noise-free frames, DN, same order as frames
  std::vector<imaging::ImageF> clean_white;
  std::optional<imaging::ImageF> clean_dark;
  double exposure_e = 0.0;                 // electrons for a unit normalised signal
  double gain_e_per_dn = 0.0;
  std::vector<std::string> frame_names;    // base names (no extension), e.g. "frame_00_TOP"
  std::string scene_truth_json = "{}";     // extra truth of calibration scenes
};

// Runs the scene.  `painting` replaces the generated painting (tests use flat patches).
Result<Simulation> Simulate(const SceneConfig& config);
Result<Simulation> SimulateWith(const SceneConfig& config, SimInputs inputs,
                                std::optional<Painting> painting = std::nullopt);

// Normalisation shared by all scenes: camera RGB of a unit-reflectance diffuser under
// the lamp SPD, divided by its largest channel (so the brightest channel of white is 1).
std::array<double, 3> WhiteRgb(const SimInputs& inputs);
std::array<double, 3> PaintRgb(const SimInputs& inputs, const spectral::Spectrum& paint);

// Per-pixel lamp geometry: direction toward the lamp and the (r_c/r)² factor, at canvas
// point p (mm, canvas frame).
struct LampAt {
  Eigen::Vector3d l;
  double falloff;
};
LampAt LampAtPoint(const imaging::Lamp& lamp, const Eigen::Vector3d& p_mm);

// The view direction at p: (0,0,1) for an orthographic camera, toward the camera otherwise.
Eigen::Vector3d ViewAtPoint(double camera_distance_mm, const Eigen::Vector3d& p_mm);

// Canvas-frame position (mm) of a pixel centre: origin at the canvas centre, y up.
inline Eigen::Vector3d PixelToCanvasMm(int x, int y, int width, int height, double pitch_mm) {
  return {(x + 0.5 - 0.5 * width) * pitch_mm, (0.5 * height - y - 0.5) * pitch_mm, 0.0};
}

// Calibration scenes (calib_scenes.cpp).
Result<Simulation> SimulateSphere(const SceneConfig& config, SimInputs inputs);
Result<Simulation> SimulateWhite(const SceneConfig& config, SimInputs inputs);
Result<Simulation> SimulateLinearity(const SceneConfig& config, SimInputs inputs);

// Renders one frame from a per-row signal callback: signal(y, out) writes 3·width expected
// electrons for row y.  Noise is drawn from Rng(seed, stream, index, y), so the result does
// not depend on the thread schedule.  `clean` (when non-null) receives the noise-free DN.
void RenderFrame(const Simulation& sim, Stream stream, uint32_t index,
                 const std::function<void(int y, double* electrons)>& signal,
                 imaging::ImageU16* frame, imaging::ImageF* clean);
bool WantsClean(const SceneConfig& config);

// Shared by the scenes: fills the stack's metadata (camera, levels, geometry) and renders
// white-board and dark frames (with noise) into sim->stack and their clean versions.
void FillStackMetadata(Simulation* sim);
void RenderWhiteAndDark(Simulation* sim);

}  // namespace impasto::sim
