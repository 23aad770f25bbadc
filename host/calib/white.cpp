#include "calib/white.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>

namespace impasto::calib {
namespace {

using imaging::ImageF;

double Median(std::vector<double> v) {
  auto mid = v.begin() + static_cast<long>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  if (v.size() % 2 == 1) return *mid;
  return 0.5 * (*mid + *std::max_element(v.begin(), mid));
}

// Mean per channel over the central half (in each axis) of the board, where its edges and
// the lens's corners do not weigh in.
std::array<double, 3> CentralMeanRgb(const ImageF& im) {
  std::array<double, 3> s{};
  size_t n = 0;
  for (int y = im.height() / 4; y < 3 * im.height() / 4; ++y) {
    for (int x = im.width() / 4; x < 3 * im.width() / 4; ++x) {
      for (int c = 0; c < std::min(3, im.channels()); ++c) s[static_cast<size_t>(c)] += im.at(x, y, c);
      ++n;
    }
  }
  for (int c = 0; c < 3; ++c) {
    const int src = std::min(c, im.channels() - 1);
    s[static_cast<size_t>(c)] = s[static_cast<size_t>(src)] / static_cast<double>(std::max<size_t>(n, 1));
  }
  return s;
}

// Block means of the luminance on a coarse grid (kBlocks × kBlocks).
constexpr int kBlocks = 12;
std::vector<double> BlockLuminance(const ImageF& im) {
  std::vector<double> out(kBlocks * kBlocks, 0.0);
  std::vector<int> count(kBlocks * kBlocks, 0);
  for (int y = 0; y < im.height(); ++y) {
    for (int x = 0; x < im.width(); ++x) {
      const int b = (y * kBlocks / im.height()) * kBlocks + x * kBlocks / im.width();
      double l = 0.0;
      for (int c = 0; c < im.channels(); ++c) l += im.at(x, y, c);
      out[static_cast<size_t>(b)] += l / im.channels();
      ++count[static_cast<size_t>(b)];
    }
  }
  for (size_t b = 0; b < out.size(); ++b) out[b] /= std::max(1, count[b]);
  return out;
}

}  // namespace

Result<ClippedMean> AverageFrames(const FrameSet& set, const WhiteOptions& opt) {
  if (set.frames.empty()) return MakeError(ErrorCode::kNotFound, "no frames", set.lamp);
  const auto& first = set.frames.front();
  for (size_t k = 0; k < set.frames.size(); ++k) {
    const auto& f = set.frames[k];
    if (!f.SameShape(first)) {
      return MakeError(ErrorCode::kInvalidArgument,
                       "frame size or channel count differs from " + set.files.front(), set.files[k]);
    }
    size_t saturated = 0;
    for (uint16_t v : f.samples()) saturated += v >= opt.white_level - 0.5;
    const double frac = static_cast<double>(saturated) / static_cast<double>(f.sample_count());
    if (set.lamp != "dark" && frac > opt.max_saturated_fraction) {
      char msg[160];
      std::snprintf(msg, sizeof msg,
                    "the board is saturated: %.2f %% of the samples reach the white level %.0f; "
                    "lower the exposure or the lamp",
                    100.0 * frac, opt.white_level);
      return MakeError(ErrorCode::kOutOfRange, msg, set.files[k]);
    }
  }
  ClippedMean out{ImageF(first.width(), first.height(), first.channels()),
                  ImageF(first.width(), first.height(), first.channels()), 0};
  const size_t n = set.frames.size();
  std::vector<double> v(n), dev(n);
  // The clipping scale: the larger of the pixel's own MAD and the set's pooled noise (the
  // median over samples of the plain standard deviation).  With 3–10 frames the MAD of one
  // pixel is itself very noisy and often tiny, which would reject good samples.
  double pooled = 0.0;
  if (n >= 3) {
    std::vector<double> sds;
    for (size_t i = 0; i < first.sample_count(); i += 7) {
      double s1 = 0.0, s2 = 0.0;
      for (size_t k = 0; k < n; ++k) s1 += set.frames[k].data()[i], s2 += std::pow(set.frames[k].data()[i], 2);
      sds.push_back(std::sqrt(std::max(0.0, (s2 - s1 * s1 / n) / (n - 1))));
    }
    pooled = Median(sds);
  }
  for (size_t i = 0; i < first.sample_count(); ++i) {
    for (size_t k = 0; k < n; ++k) v[k] = set.frames[k].data()[i];
    double centre = v[0], sigma = opt.sigma_floor;
    if (n >= 3) {
      centre = Median(v);
      for (size_t k = 0; k < n; ++k) dev[k] = std::abs(v[k] - centre);
      // 1.4826 MAD estimates σ for a normal law.
      sigma = std::max({opt.sigma_floor, pooled, 1.4826 * Median(dev)});
    }
    double sum = 0.0, sq = 0.0;
    int kept = 0;
    for (size_t k = 0; k < n; ++k) {
      if (n >= 3 && std::abs(v[k] - centre) > opt.clip_sigma * sigma) {
        ++out.rejected;
        continue;
      }
      sum += v[k], sq += v[k] * v[k], ++kept;
    }
    const double mean = sum / kept;
    const double var = kept > 1 ? std::max(0.0, (sq - kept * mean * mean) / (kept - 1)) : 0.0;
    out.mean.data()[i] = static_cast<float>(mean);
    out.stddev.data()[i] = static_cast<float>(std::sqrt(var));
  }
  return out;
}

Result<WhiteCalibration> CalibrateWhite(const std::vector<FrameSet>& sets,
                                        const std::optional<FrameSet>& dark,
                                        const std::vector<std::optional<Eigen::Vector3d>>& pos,
                                        const WhiteOptions& opt) {
  if (sets.empty()) return MakeError(ErrorCode::kNotFound, "no white-board frames");
  WhiteCalibration cal;
  if (dark) {
    IMPASTO_ASSIGN_OR_RETURN(ClippedMean d, AverageFrames(*dark, opt));
    cal.dark = std::move(d.mean);
    cal.dark_stddev = std::move(d.stddev);
    cal.dark_files = dark->files;
  }
  for (const FrameSet& s : sets) {
    IMPASTO_ASSIGN_OR_RETURN(ClippedMean m, AverageFrames(s, opt));
    if (cal.dark) {
      if (!cal.dark->SameShape(m.mean)) {
        return MakeError(ErrorCode::kInvalidArgument, "size differs from the dark frame",
                         s.files.front());
      }
      for (size_t i = 0; i < m.mean.sample_count(); ++i) {
        m.mean.data()[i] = std::max(0.0f, m.mean.data()[i] - cal.dark->data()[i]);
      }
    }
    LampWhite w;
    w.lamp = s.lamp;
    w.frames = static_cast<int>(s.frames.size());
    w.rejected_samples = m.rejected;
    w.mean_rgb = CentralMeanRgb(m.mean);
    w.mean = std::move(m.mean);
    w.stddev = std::move(m.stddev);
    cal.lamps.push_back(std::move(w));
  }
  const size_t nl = cal.lamps.size();
  if (nl < 3) return cal;  // "departs from the others" needs a majority to compare with
  std::vector<double> rs, bs, ls;
  for (const LampWhite& w : cal.lamps) {
    const double sum = w.mean_rgb[0] + w.mean_rgb[1] + w.mean_rgb[2];
    rs.push_back(w.mean_rgb[0] / sum), bs.push_back(w.mean_rgb[2] / sum), ls.push_back(sum / 3);
  }
  // With lamp positions, the level is compared after dividing by the near-light model at the
  // canvas centre (cos θ / r² = z / r³): a lamp nearer or more overhead is brighter by design.
  bool positions_known = pos.size() == nl;
  for (const auto& p : pos) positions_known = positions_known && p.has_value();
  if (positions_known) {
    for (size_t j = 0; j < nl; ++j) ls[j] /= pos[j]->z() / std::pow(pos[j]->norm(), 3);
  }
  const double mr = Median(rs), mb = Median(bs), ml = Median(ls);
  char msg[200];
  for (size_t j = 0; j < nl; ++j) {
    if (std::abs(rs[j] - mr) > opt.colour_tolerance || std::abs(bs[j] - mb) > opt.colour_tolerance) {
      std::snprintf(msg, sizeof msg, "colour: r = %.4f, b = %.4f against the lamps' median r = "
                    "%.4f, b = %.4f (tolerance %.3f)", rs[j], bs[j], mr, mb, opt.colour_tolerance);
      cal.lamps[j].flags.push_back(msg);
    }
    if (std::abs(ls[j] / ml - 1.0) > opt.level_tolerance) {
      std::snprintf(msg, sizeof msg, "level%s: %+.0f %% from the lamps' median",
                    positions_known ? " (after cos/r^2)" : "", 100.0 * (ls[j] / ml - 1.0));
      cal.lamps[j].flags.push_back(msg);
    }
  }
  // Falloff against the near-light model: irradiance on the board E ∝ cos θ / r² =
  // (L − X)_z / |L − X|³.  The ratio measured / model, divided by the lamps' median ratio map
  // (which carries the lens vignetting and the board's own unevenness), is flat for a lamp
  // that behaves like the others.
  if (!positions_known || !(opt.pixel_pitch_mm > 0.0)) return cal;
  const int w_px = cal.lamps[0].mean.width(), h_px = cal.lamps[0].mean.height();
  std::vector<std::vector<double>> ratio(nl);
  for (size_t j = 0; j < nl; ++j) {
    const auto blocks = BlockLuminance(cal.lamps[j].mean);
    double mean = 0.0;
    for (int b = 0; b < kBlocks * kBlocks; ++b) {
      const double u = ((b % kBlocks) + 0.5) * w_px / kBlocks - 0.5 * w_px;
      const double v = ((b / kBlocks) + 0.5) * h_px / kBlocks - 0.5 * h_px;
      const Eigen::Vector3d x(u * opt.pixel_pitch_mm, -v * opt.pixel_pitch_mm, 0.0);
      const Eigen::Vector3d d = *pos[j] - x;
      const double model = d.z() / std::pow(d.norm(), 3);
      ratio[j].push_back(model > 0 ? blocks[static_cast<size_t>(b)] / model : 0.0);
      mean += ratio[j].back();
    }
    for (double& r : ratio[j]) r /= mean / (kBlocks * kBlocks);
  }
  for (size_t j = 0; j < nl; ++j) {
    double sq = 0.0;
    for (int b = 0; b < kBlocks * kBlocks; ++b) {
      std::vector<double> col;
      for (size_t k = 0; k < nl; ++k) col.push_back(ratio[k][static_cast<size_t>(b)]);
      const double m = Median(col);
      sq += m > 0 ? std::pow(ratio[j][static_cast<size_t>(b)] / m - 1.0, 2) : 0.0;
    }
    cal.lamps[j].falloff_rms = std::sqrt(sq / (kBlocks * kBlocks));
    if (cal.lamps[j].falloff_rms > opt.falloff_tolerance) {
      std::snprintf(msg, sizeof msg, "falloff: departs from the near-light model by %.1f %% RMS "
                    "more than the other lamps (tolerance %.1f %%): is the lamp aimed or "
                    "positioned as calibrated?", 100 * cal.lamps[j].falloff_rms,
                    100 * opt.falloff_tolerance);
      cal.lamps[j].flags.push_back(msg);
    }
  }
  return cal;
}

}  // namespace impasto::calib
