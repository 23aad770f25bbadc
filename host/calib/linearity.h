// `impasto calibrate linearity`: the camera's linear range and clipping threshold from an
// exposure series of a (not necessarily uniform) white board.
//
// Model: a pixel's code value is v = b + g_p · t up to the threshold, where b is the black
// level, g_p the pixel's gain (light × sensitivity) and t the exposure.  g_p comes from the
// frames well below saturation; every (pixel, frame) pair then compares the measured v − b
// with the prediction g_p · t.  The threshold is the code value where the median ratio first
// departs from 1 by more than 1 % (issue item 3): it becomes the stack's white_level, the
// clipping threshold the estimator uses.  A board with falloff spreads each frame over a
// range of levels, so the response curve is sampled densely between exposure steps.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "common/result.h"
#include "imaging/image.h"

namespace impasto::calib {

struct ExposureFrame {
  std::string file;
  double exposure_ms = 0.0;
  imaging::ImageU16 image;
};

struct LinearityOptions {
  double max_departure = 0.01;  // the 1 %
  // Frames whose 99th percentile is below this fraction of the series' brightest level
  // define the per-pixel gains.
  double linear_fraction = 0.5;
  int max_samples = 20000;  // pixels sampled per frame (a regular grid)
};

struct ChannelLinearity {
  double threshold = 0.0;         // code value where the response departs by max_departure
  double saturation_level = 0.0;  // highest level the sensor delivers (99.9th percentile)
  double rms_departure = 0.0;     // RMS of (ratio − 1) below the threshold
  bool reached = true;            // false when the series never departs (threshold = max seen)
};

struct LinearityResult {
  double white_level = 0.0;  // min over channels of the thresholds: the clipping threshold
  double black_level = 0.0;  // mean over channels
  std::vector<double> black_per_channel;
  std::vector<ChannelLinearity> channels;
  std::vector<std::string> files;  // in exposure order
  std::vector<double> exposures_ms;
  std::vector<double> median_response;  // per frame, black-subtracted, mean of channels
  int linear_frames = 0;
  std::string black_source;  // "dark frame <file>" or "intercept of the linear fit"
};

// Errors name the frame: sizes differ, two frames share an exposure, a frame darker than a
// shorter exposure (the series is not monotonic), too few frames below saturation.
Result<LinearityResult> MeasureLinearity(std::vector<ExposureFrame> frames,
                                         const std::optional<ExposureFrame>& dark,
                                         const LinearityOptions& options);

// Reads a series directory: exposures from series.csv ("file,exposure_ms", header line,
// '#' comments) when present, else from names ending in _<number>ms (white_12.5ms.tif).
// A file whose stem starts with "dark" (or with exposure 0) is the dark frame.
struct ExposureSeries {
  std::vector<ExposureFrame> frames;
  std::optional<ExposureFrame> dark;
};
Result<ExposureSeries> ReadExposureSeries(const std::filesystem::path& dir);

Status WriteLinearityJson(const LinearityResult& result, const std::filesystem::path& path);
Result<LinearityResult> ReadLinearityJson(const std::filesystem::path& path);

}  // namespace impasto::calib
