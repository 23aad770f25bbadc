// `impasto calibrate white`: the flat-field references (METHOD.md §2 and eqs 3, 6).
//
// Per lamp, several white-board frames are averaged with per-pixel sigma clipping (median
// centre, MAD scale: a single outlier among few frames cannot hide inside its own standard
// deviation), keeping the standard deviation of the kept samples; likewise the dark frames.
// Each lamp is then compared with the others: its colour (chromaticity of the mean board)
// and its level, and — when lamp positions are known — its falloff against the near-light
// model E ∝ cos θ / r², which a lamp that is aimed wrongly, or a different bulb, departs from.
#pragma once

#include <array>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "common/result.h"
#include "imaging/image.h"

namespace impasto::calib {

struct WhiteOptions {
  double clip_sigma = 3.0;
  double sigma_floor = 1.0;         // code values: quantisation, so equal frames keep everything
  double white_level = 65535.0;     // code value of clipping (from calibrate linearity)
  double max_saturated_fraction = 0.001;  // of a frame's samples at/above white_level
  double colour_tolerance = 0.02;   // departure of r = R/(R+G+B) or b from the lamps' median
  double level_tolerance = 0.25;    // relative departure of the mean level
  double falloff_tolerance = 0.03;  // RMS of the falloff ratio map's departure (near model)
  double pixel_pitch_mm = 0.0;      // for the falloff check (with lamp positions)
};

struct FrameSet {
  std::string lamp;                 // "dark" for the dark frames
  std::vector<std::string> files;
  std::vector<imaging::ImageU16> frames;
};

struct LampWhite {
  std::string lamp;
  imaging::ImageF mean;    // code values, dark-subtracted
  imaging::ImageF stddev;  // of the kept samples, per pixel and channel
  int frames = 0;
  size_t rejected_samples = 0;
  std::array<double, 3> mean_rgb{};  // over the central half of the board
  double falloff_rms = -1.0;         // departure from the near-light model (-1: not checked)
  std::vector<std::string> flags;    // "colour: …", "level: …", "falloff: …"
};

struct WhiteCalibration {
  std::vector<LampWhite> lamps;
  std::optional<imaging::ImageF> dark;
  std::optional<imaging::ImageF> dark_stddev;
  std::vector<std::string> dark_files;
};

// Sigma-clipped mean and standard deviation of equally sized frames.  Errors name the frame:
// a size mismatch, or a saturated board (more than max_saturated_fraction of its samples at
// or above white_level: lower the exposure).
struct ClippedMean {
  imaging::ImageF mean, stddev;
  size_t rejected = 0;
};
Result<ClippedMean> AverageFrames(const FrameSet& set, const WhiteOptions& options);

// `lamp_positions_mm` (same order as `sets`, may be empty) enables the falloff check.
Result<WhiteCalibration> CalibrateWhite(const std::vector<FrameSet>& sets,
                                        const std::optional<FrameSet>& dark,
                                        const std::vector<std::optional<Eigen::Vector3d>>& lamp_positions_mm,
                                        const WhiteOptions& options);

// Directory layout: <lamp>.tif or <lamp>@<k>.tif (several frames of one lamp), dark*.tif for
// the dark frames (png or tif); sets in order of lamp name.  A directory with a stack
// manifest (the simulator's --scene white) gives one frame per lamp and its dark frame.
Result<std::vector<FrameSet>> ReadFrameSets(const std::filesystem::path& dir,
                                            std::optional<FrameSet>* dark);

// Writes white.json and, per lamp, white_<lamp>.exr and white_<lamp>_std.exr (float, code
// values), and dark.exr / dark_std.exr, into `dir` (each file atomically).
Status WriteWhiteCalibration(const WhiteCalibration& cal, const std::filesystem::path& dir);

}  // namespace impasto::calib
