// CompareNormals / CompareSpectra: see evaluate.h.
#include "estimator/evaluate.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <map>

#include "estimator/basis.h"
#include "spectral/colour.h"

namespace impasto::estimator {

namespace {

double Percentile(std::vector<float>& v, double q) {
  if (v.empty()) return 0.0;
  const size_t k = std::min(v.size() - 1, static_cast<size_t>(q * static_cast<double>(v.size() - 1) + 0.5));
  std::nth_element(v.begin(), v.begin() + static_cast<long>(k), v.end());
  return v[k];
}

double Rmse(const spectral::Spectrum& a, const spectral::Spectrum& b) {
  double ss = 0.0;
  for (int i = 0; i < spectral::kNumSamples; ++i) ss += (a[i] - b[i]) * (a[i] - b[i]);
  return std::sqrt(ss / spectral::kNumSamples);
}

}  // namespace

Result<NormalErrors> CompareNormals(const archive::Archive& a, const imaging::ImageF& truth,
                                    const imaging::ImageU16* mask) {
  if (truth.width() != a.width() || truth.height() != a.height() || truth.channels() != 3) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "truth normals are " + std::to_string(truth.width()) + "x" + std::to_string(truth.height()) +
                         "x" + std::to_string(truth.channels()) + ", the archive is " +
                         std::to_string(a.width()) + "x" + std::to_string(a.height()) + " (3 channels needed)",
                     "truth");
  }
  if (mask && !mask->SameSize(a.normal_x)) {
    return MakeError(ErrorCode::kInvalidArgument, "mask size differs from the archive's", "mask");
  }
  NormalErrors e;
  std::vector<float> errors;
  double sum = 0.0;
  for (int y = 0; y < a.height(); ++y) {
    for (int x = 0; x < a.width(); ++x) {
      if (mask && mask->at(x, y, 0) == 0) continue;
      const Eigen::Vector3d t(truth.at(x, y, 0), truth.at(x, y, 1), truth.at(x, y, 2));
      const double tn = t.norm();
      if (!(tn > 0.5) || !std::isfinite(tn)) continue;  // no truth here (background)
      ++e.pixels;
      if (a.confidence.at(x, y) <= 0.0f) continue;
      const double nx = a.normal_x.at(x, y), ny = a.normal_y.at(x, y);
      const Eigen::Vector3d n(nx, ny, std::sqrt(std::max(0.0, 1.0 - nx * nx - ny * ny)));
      const double deg = std::acos(std::clamp(n.dot(t / tn), -1.0, 1.0)) * 180.0 / M_PI;
      errors.push_back(static_cast<float>(deg));
      sum += deg;
    }
  }
  e.evaluated = static_cast<int64_t>(errors.size());
  e.flagged_fraction = e.pixels > 0 ? 1.0 - static_cast<double>(e.evaluated) / e.pixels : 0.0;
  if (!errors.empty()) {
    e.mean_deg = sum / static_cast<double>(errors.size());
    e.median_deg = Percentile(errors, 0.5);
    e.p95_deg = Percentile(errors, 0.95);
  }
  return e;
}

double ReflectanceDeltaE00(const spectral::Spectrum& a, const spectral::Spectrum& b,
                           const spectral::Spectrum& illuminant, const spectral::Cmfs& cmfs) {
  const spectral::Xyz white = spectral::WhitePoint(illuminant, cmfs);
  return spectral::DeltaE2000(spectral::XyzToLab(spectral::ReflectanceToXyz(a, illuminant, cmfs), white),
                              spectral::XyzToLab(spectral::ReflectanceToXyz(b, illuminant, cmfs), white));
}

Result<SpectralErrors> CompareSpectra(const archive::Archive& a, const TruthSpectrumAt& truth,
                                      const spectral::Spectrum& capture, int64_t max_samples) {
  IMPASTO_ASSIGN_OR_RETURN(spectral::Cmfs cmfs, spectral::LoadObserver());
  // The viewing illuminants, in the order of `sums` below: the capture lamp, then the three
  // the issue names (D65 daylight, A tungsten, FL11 three-band fluorescent).
  struct View {
    spectral::Spectrum spd;
    spectral::Xyz white;
  };
  std::array<View, 4> views;
  views[0].spd = capture;
  const std::array<const char*, 3> names{"D65", "A", "FL11"};
  for (size_t i = 0; i < names.size(); ++i) {
    IMPASTO_ASSIGN_OR_RETURN(views[i + 1].spd, spectral::LoadIlluminant(names[i]));
  }
  // Checked before WhitePoint, which treats a zero ∫E ȳ as a caller bug: only the capture
  // SPD (read from the archive) can be zero; the library's tables are not.
  const double seen = spectral::Integrate(capture, cmfs.y);
  if (!(seen > 0.0) || !std::isfinite(seen)) {
    return MakeError(ErrorCode::kInvalidArgument, "the capture illuminant has no energy the observer sees",
                     "capture_illuminant_spd");
  }
  for (View& v : views) v.white = spectral::WhitePoint(v.spd, cmfs);
  const auto lab = [&cmfs](const spectral::Spectrum& r, const View& v) {
    return spectral::XyzToLab(spectral::ReflectanceToXyz(r, v.spd, cmfs), v.white);
  };
  Basis basis;
  basis.functions = a.basis;
  const double pixels = static_cast<double>(a.width()) * a.height();
  const int step = std::max(1, static_cast<int>(std::ceil(std::sqrt(pixels / std::max<int64_t>(1, max_samples)))));
  // The truth is piecewise constant (regions): cache what depends on it alone.
  struct TruthCache {
    double projection_rmse;
    std::array<spectral::Lab, 4> lab;
  };
  std::map<const spectral::Spectrum*, TruthCache> cache;
  SpectralErrors e;
  double s_rmse = 0.0, s_proj = 0.0;
  std::array<double, 4> sums{};
  for (int y = 0; y < a.height(); y += step) {
    for (int x = 0; x < a.width(); x += step) {
      if (a.confidence.at(x, y) <= 0.0f) continue;
      const spectral::Spectrum* t = truth(x, y);
      if (!t) continue;
      auto it = cache.find(t);
      if (it == cache.end()) {
        TruthCache c;
        c.projection_rmse = Rmse(*t, Reconstruct(basis, ProjectOntoBasis(basis, *t)));
        for (size_t i = 0; i < views.size(); ++i) c.lab[i] = lab(*t, views[i]);
        it = cache.emplace(t, c).first;
      }
      const std::array<double, 3> sigma{a.coefficients[0].at(x, y), a.coefficients[1].at(x, y),
                                        a.coefficients[2].at(x, y)};
      const spectral::Spectrum est = Reconstruct(basis, sigma);
      s_rmse += Rmse(*t, est);
      s_proj += it->second.projection_rmse;
      for (size_t i = 0; i < views.size(); ++i) {
        sums[i] += spectral::DeltaE2000(lab(est, views[i]), it->second.lab[i]);
      }
      ++e.evaluated;
    }
  }
  if (e.evaluated > 0) {
    const double n = static_cast<double>(e.evaluated);
    e.mean_rmse = s_rmse / n;
    e.mean_projection_rmse = s_proj / n;
    e.rmse_ratio = e.mean_projection_rmse > 0.0 ? e.mean_rmse / e.mean_projection_rmse : 0.0;
    e.mean_de00_capture = sums[0] / n;
    e.mean_de00_d65 = sums[1] / n;
    e.mean_de00_a = sums[2] / n;
    e.mean_de00_fl11 = sums[3] / n;
  }
  return e;
}

}  // namespace impasto::estimator
