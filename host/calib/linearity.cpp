#include "calib/linearity.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace impasto::calib {
namespace {

double Percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  const size_t k = std::min(v.size() - 1, static_cast<size_t>(q * static_cast<double>(v.size() - 1) + 0.5));
  std::nth_element(v.begin(), v.begin() + static_cast<long>(k), v.end());
  return v[k];
}

std::string FrameName(const ExposureFrame& f) {
  char buf[64];
  std::snprintf(buf, sizeof buf, " (exposure %g ms)", f.exposure_ms);
  return f.file + buf;
}

// The threshold of one channel from (predicted, measured) pairs: the median ratio in
// logarithmic bins of the prediction; the first bin (with its successor, against noise) that
// departs by more than max_departure, interpolated linearly against the last good bin.
ChannelLinearity Threshold(const std::vector<std::pair<double, double>>& pairs, double max_dep) {
  ChannelLinearity out;
  double lo = 1e300, hi = 0.0, top = 0.0;
  for (const auto& [x, y] : pairs) {
    if (x > 0) lo = std::min(lo, x), hi = std::max(hi, x);
    top = std::max(top, y);
  }
  constexpr int kBins = 400;
  const double lo_log = std::log(std::max(lo, 1.0)), span = std::log(hi) - lo_log;
  std::vector<std::vector<double>> ratios(kBins);
  std::vector<double> ys;
  for (const auto& [x, y] : pairs) {
    ys.push_back(y);
    if (x < 1.0) continue;
    const int b = std::clamp(static_cast<int>((std::log(x) - lo_log) / span * kBins), 0, kBins - 1);
    ratios[static_cast<size_t>(b)].push_back(y / x);
  }
  out.saturation_level = Percentile(ys, 0.999);
  std::vector<double> centre, dep;
  // Below a tenth of the highest level the ratio is dominated by noise (and the gains were
  // fitted there): the departure is searched above it.
  const double floor = 0.1 * Percentile(ys, 0.999);
  for (int b = 0; b < kBins; ++b) {
    if (ratios[static_cast<size_t>(b)].size() < 8) continue;
    if (std::exp(lo_log + (b + 0.5) * span / kBins) < floor) continue;
    centre.push_back(std::exp(lo_log + (b + 0.5) * span / kBins));
    dep.push_back(1.0 - Percentile(ratios[static_cast<size_t>(b)], 0.5));
  }
  double sq = 0.0;
  int n = 0;
  for (size_t i = 0; i < dep.size(); ++i) {
    // Departing: this bin and the next two (or all that remain), against noise.
    bool departs = dep[i] > max_dep;
    for (size_t k = i + 1; k < std::min(dep.size(), i + 3); ++k) departs = departs && dep[k] > max_dep;
    if (!departs) {
      sq += dep[i] * dep[i], ++n;
      continue;
    }
    double x_star = centre[i];
    if (i > 0) {
      const double f = (max_dep - dep[i - 1]) / (dep[i] - dep[i - 1]);
      x_star = centre[i - 1] + std::clamp(f, 0.0, 1.0) * (centre[i] - centre[i - 1]);
    }
    out.threshold = x_star * (1.0 - max_dep);  // the measured level at that point
    out.rms_departure = n > 0 ? std::sqrt(sq / n) : 0.0;
    return out;
  }
  out.reached = false;
  out.threshold = top;
  out.rms_departure = n > 0 ? std::sqrt(sq / n) : 0.0;
  return out;
}

}  // namespace

Result<LinearityResult> MeasureLinearity(std::vector<ExposureFrame> frames,
                                         const std::optional<ExposureFrame>& dark,
                                         const LinearityOptions& opt) {
  if (frames.size() < 3) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "an exposure series needs at least 3 frames (got " +
                         std::to_string(frames.size()) + ")");
  }
  std::stable_sort(frames.begin(), frames.end(),
                   [](const auto& a, const auto& b) { return a.exposure_ms < b.exposure_ms; });
  const auto& first = frames.front().image;
  for (size_t k = 0; k < frames.size(); ++k) {
    if (!(frames[k].exposure_ms > 0.0) || !std::isfinite(frames[k].exposure_ms)) {
      return MakeError(ErrorCode::kInvalidArgument, "exposure must be positive", FrameName(frames[k]));
    }
    if (!frames[k].image.SameShape(first)) {
      return MakeError(ErrorCode::kInvalidArgument, "frame size or channels differ from " +
                       frames.front().file, frames[k].file);
    }
    if (k > 0 && frames[k].exposure_ms == frames[k - 1].exposure_ms) {
      return MakeError(ErrorCode::kInvalidArgument,
                       "two frames share one exposure (" + frames[k - 1].file + ")",
                       FrameName(frames[k]));
    }
  }
  if (dark && !dark->image.SameShape(first)) {
    return MakeError(ErrorCode::kInvalidArgument, "dark frame size differs from the series", dark->file);
  }
  const int ch = first.channels();
  const size_t stride = std::max<size_t>(1, static_cast<size_t>(std::sqrt(
      static_cast<double>(first.pixel_count()) / opt.max_samples)));
  std::vector<size_t> pix;  // sampled pixel indices on a regular grid
  for (int y = 0; y < first.height(); y += static_cast<int>(stride)) {
    for (int x = 0; x < first.width(); x += static_cast<int>(stride)) {
      pix.push_back(static_cast<size_t>(y) * first.width() + x);
    }
  }
  LinearityResult res;
  const size_t nf = frames.size();
  for (const auto& f : frames) res.files.push_back(f.file), res.exposures_ms.push_back(f.exposure_ms);
  // Frame medians (per channel), for the black level, monotonicity and the linear frames.
  std::vector<std::vector<double>> med(nf, std::vector<double>(static_cast<size_t>(ch)));
  std::vector<double> p99(nf);
  double brightest = 0.0;
  for (size_t k = 0; k < nf; ++k) {
    std::vector<double> all;
    for (int c = 0; c < ch; ++c) {
      std::vector<double> v;
      for (size_t p : pix) v.push_back(frames[k].image.data()[p * ch + c]);
      med[k][static_cast<size_t>(c)] = Percentile(v, 0.5);
      all.insert(all.end(), v.begin(), v.end());
    }
    p99[k] = Percentile(all, 0.99);
    brightest = std::max(brightest, p99[k]);
  }
  std::vector<size_t> linear;
  for (size_t k = 0; k < nf; ++k) {
    if (p99[k] < opt.linear_fraction * brightest) linear.push_back(k);
  }
  if (linear.size() < 2) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "fewer than two frames lie well below saturation (99th percentile under " +
                         std::to_string(static_cast<int>(100 * opt.linear_fraction)) +
                         " % of the brightest): add shorter exposures",
                     frames.front().file);
  }
  res.linear_frames = static_cast<int>(linear.size());
  for (int c = 0; c < ch; ++c) {
    double b = 0.0;
    if (dark) {
      std::vector<double> v;
      for (size_t p : pix) v.push_back(dark->image.data()[p * ch + c]);
      b = Percentile(v, 0.5);
      res.black_source = "dark frame " + dark->file;
    } else {
      // Intercept of the least-squares line median = b + s·t over the linear frames.
      double st = 0, sm = 0, stt = 0, stm = 0;
      for (size_t k : linear) {
        const double t = frames[k].exposure_ms, m = med[k][static_cast<size_t>(c)];
        st += t, sm += m, stt += t * t, stm += t * m;
      }
      const double n = static_cast<double>(linear.size());
      b = std::max(0.0, (sm * stt - st * stm) / (n * stt - st * st));
      res.black_source = "intercept of the linear fit";
    }
    res.black_per_channel.push_back(b);
  }
  for (size_t k = 0; k < nf; ++k) {
    double m = 0.0;
    for (int c = 0; c < ch; ++c) m += med[k][static_cast<size_t>(c)] - res.black_per_channel[static_cast<size_t>(c)];
    res.median_response.push_back(m / ch);
    if (k == 0) continue;
    // Equal within noise is allowed (the plateau past saturation); darker is not.
    const double prev = res.median_response[k - 1];
    if (res.median_response[k] < prev - (0.002 * std::abs(prev) + 2.0)) {
      return MakeError(ErrorCode::kInvalidArgument,
                       "the exposure series is not monotonic: this frame is darker (median " +
                           std::to_string(static_cast<int>(res.median_response[k])) + ") than " +
                           FrameName(frames[k - 1]) + " (median " +
                           std::to_string(static_cast<int>(prev)) + ")",
                       FrameName(frames[k]));
    }
  }
  for (int c = 0; c < ch; ++c) {
    const double b = res.black_per_channel[static_cast<size_t>(c)];
    std::vector<std::pair<double, double>> pairs;
    pairs.reserve(pix.size() * nf);
    for (size_t p : pix) {
      double stv = 0.0, stt = 0.0;
      for (size_t k : linear) {
        const double t = frames[k].exposure_ms;
        stv += t * (frames[k].image.data()[p * ch + c] - b);
        stt += t * t;
      }
      const double g = stv / stt;  // least squares through the origin: v − b = g t
      if (!(g > 0.0)) continue;
      for (size_t k = 0; k < nf; ++k) {
        pairs.emplace_back(g * frames[k].exposure_ms, frames[k].image.data()[p * ch + c] - b);
      }
    }
    if (pairs.size() < 100 * nf) {
      return MakeError(ErrorCode::kInvalidArgument,
                       "too few pixels respond to light in channel " + std::to_string(c) +
                           " (is the board in the frame and lit?)",
                       frames.back().file);
    }
    ChannelLinearity cl = Threshold(pairs, opt.max_departure);
    cl.threshold += b;
    cl.saturation_level += b;
    res.channels.push_back(cl);
  }
  res.white_level = res.channels.front().threshold;
  res.black_level = 0.0;
  for (int c = 0; c < ch; ++c) {
    res.white_level = std::min(res.white_level, res.channels[static_cast<size_t>(c)].threshold);
    res.black_level += res.black_per_channel[static_cast<size_t>(c)] / ch;
  }
  return res;
}

}  // namespace impasto::calib
