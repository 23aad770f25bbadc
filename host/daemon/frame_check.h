// Checks a frame the moment the camera delivers it, so a bad capture fails the job at once
// (lamps off) instead of after nine lamps' worth of light dose.
#pragma once

#include <string>

#include "common/result.h"
#include "imaging/image.h"

namespace impasto::daemon {

struct FrameLimits {
  int width_px = 0;   // expected size (0 = take the first frame's)
  int height_px = 0;
  double black_level = 0.0;
  double white_level = 65535.0;
  double saturation_fraction = 0.98;   // a sample ≥ this × white_level is clipped (the
                                       // estimator's own threshold, estimator.h)
  double max_saturated_fraction = 0.01;
  double min_signal_fraction = 0.01;   // lamp frames: mean above black / (white − black)
  double max_dark_fraction = 0.05;     // the dark frame: mean above black / (white − black)
};

struct FrameStats {
  double mean_above_black_fraction = 0.0;
  double saturated_fraction = 0.0;
};

FrameStats MeasureFrame(const imaging::ImageU16& frame, const FrameLimits& limits);

// `what` names the frame in errors ("frame 3 (lamp AZ045)").  `dark`: the frame was taken with
// every lamp off, so it must be dark rather than bright enough.
Status CheckFrame(const imaging::ImageU16& frame, const FrameLimits& limits, bool dark,
                  const std::string& what);

}  // namespace impasto::daemon
