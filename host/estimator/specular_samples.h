// The sample side of the specular fit (METHOD.md §5.2): smoothing the normal field, turning
// one highlight into a point (φ, ρ_S) of eq. (17), and resampling those points to an even
// density along φ.  Separate from the fit so each step is tested on its own.
#pragma once

#include <vector>

#include <Eigen/Core>

#include "estimator/specular.h"
#include "imaging/image.h"

namespace impasto::estimator {

// The smoothed unit normal at each candidate's pixel: a 2-D Gaussian (σ = sigma_px, OpenCV)
// over each channel of the normal field, then renormalised; only the window around the
// candidates is filtered, one channel at a time, so a 24 MP field costs one float plane of
// scratch.  sigma_px ≤ 0 returns the normals as they are.  A candidate whose neighbourhood is
// mostly invalid (non-finite or zero normals; smoothed length < 0.5) gets the zero vector.
std::vector<Eigen::Vector3d> SmoothedNormalsAt(const imaging::ImageF& normals,
                                               const std::vector<SpecularCandidate>& candidates,
                                               double sigma_px);

// The intensity of ρ_S over the channels, ‖ρ_S‖/√3 (RMS, so that a white-coloured highlight
// of height s in each channel has intensity s: β stays per channel, in white-board units).
// 0 for a non-finite ρ_S or one whose mean is not positive (no highlight, only noise).
double SpecularIntensity(const Eigen::Vector3d& rho_s);

struct TransformedSample {
  bool usable = false;
  double phi_rad = 0.0;    // angle between n and the bisector q
  double rho_s = 0.0;      // eq. (17): intensity · cosθ_l · cosθ_v / (G F), = β·D(φ,γ) ideally
  double intensity = 0.0;  // the untransformed ‖ρ_S‖/√3 (white units), for the reliability test
};

// Eq. (17) for one sample.  ρ′ of eq. (15) was divided by cos θ_l, so the intensity is
// β D F G / (cos θ_v cos θ_l) for data made with render::TsSpecularFactor; multiplying by
// cos θ_l cos θ_v / (G F) leaves exactly β·D(φ, γ).  Unusable (not NaN) where the sample is
// self-shadowed or unseen, or G·F is too small to divide by (grazing, masked).
TransformedSample TransformSpecularSample(const Eigen::Vector3d& normal,
                                          const Eigen::Vector3d& light,
                                          const Eigen::Vector3d& view, double intensity,
                                          double refractive_index);

struct ResampledPoints {
  // What the least squares sees: real observations, each with weight 1/(kept in its bin),
  // so every occupied φ bin counts once however many pixels fell into it.
  std::vector<double> phi_rad, rho_s, weight;
  // One representative per occupied bin (its median sample by ρ_S), for reports.
  std::vector<double> bin_phi_rad, bin_rho_s;
  int bins_used = 0;
  int reliable_samples = 0;  // samples at or above min_intensity in the reliable bins
};

// Even density along φ: equal-width bins; a bin is reliable when the MEDIAN intensity of its
// samples reaches min_intensity (so a far-tail bin where only outliers rise above the
// threshold is dropped, while per-sample thresholding would keep exactly those outliers).
// The φ range is that of the reliable bins of a first pass at 4× the resolution.  In each
// reliable bin the central half of the samples by ρ_S is kept (a trimmed median: outliers of
// either sign drop out), thinned evenly to at most max_per_bin.  Keeping actual samples
// rather than bin means keeps noise-free data exactly on the curve β·D(φ,γ).
ResampledPoints ResampleEvenly(const std::vector<TransformedSample>& samples, int bins,
                               int max_per_bin, double min_intensity);

}  // namespace impasto::estimator
