// Sample extraction and resampling for the specular fit (see specular_samples.h).
#include "estimator/specular_samples.h"

#include <algorithm>
#include <utility>
#include <cmath>
#include <numeric>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "render/reflection.h"

namespace impasto::estimator {
namespace {

// Below this G·F the division of eq. (17) would amplify the sample's noise more than a
// thousandfold (F ≥ 0.034 at normal incidence for n = 1.45, so only strong masking, G → 0,
// gets here); such samples say nothing about D and are left out.
constexpr double kMinGeometryFresnel = 1e-3;
// A smoothed normal shorter than this had mostly invalid neighbours (zero vectors).
constexpr double kMinSmoothedLength = 0.5;

bool ValidNormal(float x, float y, float z) {
  return std::isfinite(x) && std::isfinite(y) && std::isfinite(z) && (x * x + y * y + z * z) > 0.25f;
}

}  // namespace

std::vector<Eigen::Vector3d> SmoothedNormalsAt(const imaging::ImageF& normals,
                                               const std::vector<SpecularCandidate>& candidates,
                                               double sigma_px) {
  std::vector<Eigen::Vector3d> out(candidates.size(), Eigen::Vector3d::Zero());
  if (candidates.empty() || normals.channels() != 3) return out;
  if (!(sigma_px > 0.0)) {
    for (size_t k = 0; k < candidates.size(); ++k) {
      const SpecularCandidate& c = candidates[k];
      const float x = normals.at(c.x, c.y, 0), y = normals.at(c.x, c.y, 1),
                  z = normals.at(c.x, c.y, 2);
      if (ValidNormal(x, y, z)) out[k] = Eigen::Vector3d(x, y, z).normalized();
    }
    return out;
  }
  // The window holding every candidate plus the kernel's reach (OpenCV's automatic kernel for
  // CV_32F spans about ±4σ), so filtering it equals filtering the whole field there.
  const int reach = static_cast<int>(std::ceil(4.0 * sigma_px)) + 1;
  int x0 = normals.width(), y0 = normals.height(), x1 = -1, y1 = -1;
  for (const SpecularCandidate& c : candidates) {
    x0 = std::min(x0, c.x);
    y0 = std::min(y0, c.y);
    x1 = std::max(x1, c.x);
    y1 = std::max(y1, c.y);
  }
  x0 = std::max(0, x0 - reach);
  y0 = std::max(0, y0 - reach);
  x1 = std::min(normals.width() - 1, x1 + reach);
  y1 = std::min(normals.height() - 1, y1 + reach);
  const int w = x1 - x0 + 1, h = y1 - y0 + 1;

  cv::Mat plane(h, w, CV_32F);
  std::vector<Eigen::Vector3f> sums(candidates.size(), Eigen::Vector3f::Zero());
  for (int ch = 0; ch < 3; ++ch) {
    for (int y = 0; y < h; ++y) {
      float* dst = plane.ptr<float>(y);
      const float* src = normals.row(y0 + y) + static_cast<size_t>(x0) * 3;
      for (int x = 0; x < w; ++x, src += 3) {
        // Invalid normals enter as zero: they dilute the average instead of poisoning it.
        dst[x] = ValidNormal(src[0], src[1], src[2]) ? src[ch] : 0.0f;
      }
    }
    cv::GaussianBlur(plane, plane, cv::Size(0, 0), sigma_px, sigma_px, cv::BORDER_REFLECT);
    for (size_t k = 0; k < candidates.size(); ++k) {
      sums[k](ch) = plane.at<float>(candidates[k].y - y0, candidates[k].x - x0);
    }
  }
  for (size_t k = 0; k < candidates.size(); ++k) {
    const Eigen::Vector3d v = sums[k].cast<double>();
    const double len = v.norm();
    if (std::isfinite(len) && len >= kMinSmoothedLength) out[k] = v / len;
  }
  return out;
}

double SpecularIntensity(const Eigen::Vector3d& rho_s) {
  if (!rho_s.allFinite() || rho_s.sum() <= 0.0) return 0.0;
  return rho_s.norm() / std::sqrt(3.0);
}

TransformedSample TransformSpecularSample(const Eigen::Vector3d& normal,
                                          const Eigen::Vector3d& light,
                                          const Eigen::Vector3d& view, double intensity,
                                          double refractive_index) {
  TransformedSample out;
  if (!std::isfinite(intensity) || !normal.allFinite() || !light.allFinite() ||
      !view.allFinite()) {
    return out;
  }
  const render::TsGeometry g = render::ComputeTsGeometry(normal, light, view);
  if (!g.lit_and_visible) return out;
  const double gf = render::TsGeometricAttenuation(g) *
                    render::FresnelDielectric(g.cos_theta_q, refractive_index);
  if (!(gf >= kMinGeometryFresnel)) return out;
  // Eq. (17): ρ_S · cos θ_l · cos θ_v / (G F).
  const double value = intensity * g.cos_theta_l * g.cos_theta_v / gf;
  if (!std::isfinite(value) || !std::isfinite(g.phi_rad)) return out;
  out.usable = true;
  out.intensity = intensity;
  out.phi_rad = g.phi_rad;
  out.rho_s = value;
  return out;
}

namespace {

// Samples of each of `bins` equal-width bins over [lo, hi], and whether each bin's median
// intensity reaches `min_intensity`.
struct Binning {
  std::vector<std::vector<size_t>> members;
  std::vector<bool> reliable;
};

Binning BinByPhi(const std::vector<TransformedSample>& samples, int bins, double lo, double hi,
                 double min_intensity) {
  Binning out;
  out.members.resize(static_cast<size_t>(bins));
  out.reliable.assign(static_cast<size_t>(bins), false);
  const double width = (hi - lo) / bins;
  for (size_t i = 0; i < samples.size(); ++i) {
    const TransformedSample& s = samples[i];
    if (!s.usable || s.phi_rad < lo || s.phi_rad > hi) continue;
    const int b = width > 0.0 ? std::clamp(static_cast<int>((s.phi_rad - lo) / width), 0, bins - 1)
                              : 0;
    out.members[static_cast<size_t>(b)].push_back(i);
  }
  std::vector<double> values;
  for (size_t b = 0; b < out.members.size(); ++b) {
    const std::vector<size_t>& m = out.members[b];
    if (m.empty()) continue;
    values.clear();
    for (size_t i : m) values.push_back(samples[i].intensity);
    const size_t mid = (values.size() - 1) / 2;
    std::nth_element(values.begin(), values.begin() + static_cast<long>(mid), values.end());
    out.reliable[b] = values[mid] >= min_intensity;
  }
  return out;
}

}  // namespace

ResampledPoints ResampleEvenly(const std::vector<TransformedSample>& samples, int bins,
                               int max_per_bin, double min_intensity) {
  ResampledPoints out;
  bins = std::max(1, bins);
  max_per_bin = std::max(1, max_per_bin);
  double lo = INFINITY, hi = -INFINITY;
  for (const TransformedSample& s : samples) {
    if (!s.usable) continue;
    lo = std::min(lo, s.phi_rad);
    hi = std::max(hi, s.phi_rad);
  }
  if (!(hi >= lo)) return out;
  // First pass: where along φ the highlight is reliable at all.
  const Binning coarse = BinByPhi(samples, 4 * bins, lo, hi, min_intensity);
  double rlo = INFINITY, rhi = -INFINITY;
  for (size_t b = 0; b < coarse.members.size(); ++b) {
    if (!coarse.reliable[b]) continue;
    for (size_t i : coarse.members[b]) {
      rlo = std::min(rlo, samples[i].phi_rad);
      rhi = std::max(rhi, samples[i].phi_rad);
    }
  }
  if (!(rhi >= rlo)) return out;
  const Binning fine = BinByPhi(samples, bins, rlo, rhi, min_intensity);
  for (size_t b = 0; b < fine.members.size(); ++b) {
    const std::vector<size_t>& m = fine.members[b];
    if (m.empty() || !fine.reliable[b]) continue;
    // (ρ_S, φ) pairs of the bin, contiguous; selections below are O(n), no full sort.
    std::vector<std::pair<double, double>> v;
    v.reserve(m.size());
    for (size_t i : m) {
      out.reliable_samples += samples[i].intensity >= min_intensity ? 1 : 0;
      v.emplace_back(samples[i].rho_s, samples[i].phi_rad);
    }
    const size_t n = v.size();
    const size_t trim = n / 4;  // drop the lowest and highest quarter by ρ_S
    const size_t first = trim, last = n - trim, kept = last - first;
    std::nth_element(v.begin(), v.begin() + static_cast<long>(first), v.end());
    std::nth_element(v.begin() + static_cast<long>(first), v.begin() + static_cast<long>(last - 1),
                     v.end());
    // [first, last) now holds the central half (in no particular order); its median sample
    // represents the bin in reports.
    const size_t median = (n - 1) / 2;
    std::nth_element(v.begin() + static_cast<long>(first), v.begin() + static_cast<long>(median),
                     v.begin() + static_cast<long>(last));
    out.bin_phi_rad.push_back(v[median].second);
    out.bin_rho_s.push_back(v[median].first);
    const size_t take = std::min(kept, static_cast<size_t>(max_per_bin));
    const double weight = 1.0 / static_cast<double>(take);
    for (size_t t = 0; t < take; ++t) {
      // Evenly strided picks over the kept range (all of it when kept ≤ max_per_bin).
      const size_t idx = first + (t * kept) / take;
      out.phi_rad.push_back(v[idx].second);
      out.rho_s.push_back(v[idx].first);
      out.weight.push_back(weight);
    }
    ++out.bins_used;
  }
  return out;
}

}  // namespace impasto::estimator
