// The lens of the calibration scenes (calib_scenes.cpp): its point-spread function applied to
// a frame of expected electrons, in two ways that agree where the image is smooth.
#pragma once

#include <vector>

namespace impasto::sim {

// Convolves `electrons` (width × height × 3, row-major) in place with a Gaussian of
// sigma_px (separable, truncated at 5 sigma where it is 4e-6 of its peak, renormalised,
// edges clamp); sigma_px <= 0 leaves it unchanged.  The input is the pixel-integrated sharp
// image, so this blurs after integration over the pixel: right where the image is smooth
// across a pixel, not for a sub-pixel source, which SplatThroughPsf handles.
void BlurPsf(int width, int height, double sigma_px, std::vector<double>* electrons);

// One point sample of the sharp image: position in pixel coordinates (centres at integers,
// y down) and its weight (signal × the area it stands for, in pixels).
struct PointSample {
  double x_px;
  double y_px;
  double weight;
};

// Adds point samples through the lens and the pixel (the right order: blur first, then
// integrate over each pixel's box) into `signal` (width × height, one value per pixel): a
// sample at s puts weight·K(x_i − s) into pixel i, with K the Gaussian integrated over the
// pixel box, K(d) = [Φ((dx + ½)/σ) − Φ((dx − ½)/σ)]·[Φ((dy + ½)/σ) − Φ((dy − ½)/σ)],
// truncated at 5σ + 1 px and renormalised (edges clamp).  sigma_px <= 0: the pixel box alone.
// A sub-pixel source blurred after integration (BlurPsf) keeps the pixel-box quantisation of
// its centroid — up to 0.06 px for a lamp image a pixel wide — this keeps its centroid exact.
void SplatThroughPsf(int width, int height, double sigma_px,
                     const std::vector<PointSample>& samples, std::vector<double>* signal);

}  // namespace impasto::sim
