// Finding mirror (chrome) spheres and their highlights in a lamp's frame.
//
// What the detector expects (the RTI habit): the sphere stands in the lit field — on the
// white board or beside the painting — so that, apart from its highlight, it shows the dark
// booth and reads as a dark disc on a brighter background.  The highlight (the lamp's image)
// is a small bright blob inside the disc.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "calib/geometry.h"
#include "common/result.h"
#include "imaging/image.h"

namespace impasto::calib {

struct SphereDetectOptions {
  double min_radius_px = 6.0;
  double max_radius_px = 0.0;      // 0 = a quarter of the smaller image side
  double min_circularity = 0.80;   // area of the blob's hull / area of its enclosing circle
  // The highlight must stand this far above the disc's own level, as a fraction of the
  // background-to-disc contrast, or the sphere has "no highlight".
  double min_highlight_contrast = 0.25;
  // A second bright blob on the same sphere counts as a second highlight when its peak
  // excess reaches this fraction of the main one's.
  double second_highlight_fraction = 0.5;
};

// Luminance (mean of the channels) of a frame as float, scaled so that `white_level` is 1.
imaging::ImageF Luminance(const imaging::ImageU16& frame, double white_level);

// All spheres in a frame, sorted by image position (top to bottom, then left to right), each
// outline fitted with sub-pixel edge points (perspective: ellipse; orthographic: circle).
// kNotFound naming `frame` when there is none.
Result<std::vector<SphereOutline>> DetectSpheres(const imaging::ImageF& luminance,
                                                 bool fit_ellipse,
                                                 const SphereDetectOptions& options,
                                                 const std::string& frame);

// Median luminance over the ring inner_r ≤ ρ < outer_r around (cx, cy) (0 when empty).
double RingMedian(const imaging::ImageF& luminance, double cx, double cy, double inner_r,
                  double outer_r);

// The lowest luminance (as Luminance() scales it) of a pixel with any channel at or above
// `white_level`; 1 when nothing clips.  Below it no channel of a pixel of that colour is
// clipped, so a highlight's skirt there is a true measurement (highlight.cpp).
double ClipLuminance(const imaging::ImageU16& frame, double white_level);

struct Highlight {
  // The lamp centre's image, sub-pixel: the centre of the log-quadratic fitted to the
  // highlight's unclipped skirt, or the intensity-weighted centroid when no fit is possible.
  Eigen::Vector2d centre_px{0.0, 0.0};
  Eigen::Vector2d centroid_px{0.0, 0.0};  // the intensity-weighted centroid, always
  bool fitted = false;                    // whether centre_px comes from the skirt fit
  int fit_pixels = 0;                     // skirt pixels the fit used
  double peak = 0.0;                      // luminance at the brightest pixel
  int pixels = 0;                         // pixels above half the peak excess
};

// The lamp's highlight on one sphere.  `clip_luminance` (ClipLuminance of the frame) bounds
// the pixels the skirt fit may use.  Errors name the frame and the sphere: no highlight
// (kNotFound), two highlights (kInvalidArgument, with both positions).
Result<Highlight> FindHighlight(const imaging::ImageF& luminance, const SphereOutline& sphere,
                                const SphereDetectOptions& options, const std::string& frame,
                                int sphere_index, double clip_luminance = 1.0);

}  // namespace impasto::calib
