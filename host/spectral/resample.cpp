// The interpolation and out-of-range policy is written down in resample.h and
// calibration/README.md.
#include "spectral/resample.h"

#include <array>
#include <cmath>
#include <string>

#include <fmt/format.h>

namespace impasto::spectral {
namespace {

// Two wavelengths closer than this are the same sample (tables print at most 0.1 nm steps; a
// float round trip of 780.0 is exact, so 1e-6 nm only absorbs decimal-to-binary noise).
constexpr double kSameWavelengthNm = 1e-6;
// Relative spread of the steps below which a grid counts as uniform.
constexpr double kUniformRelTol = 1e-6;
// Sprague needs the two neighbours on each side of an interval plus the interval itself.
constexpr int kSpragueMinSamples = 6;

std::string Nm(double v) { return fmt::format("{:g} nm", v); }

bool IsUniform(std::span<const double> wl) {
  const double step = wl[1] - wl[0];
  for (size_t i = 2; i < wl.size(); ++i) {
    if (std::abs((wl[i] - wl[i - 1]) - step) > kUniformRelTol * step) return false;
  }
  return true;
}

// The source values extended by two points at each end with the CIE 167:2005 boundary
// coefficients (/209), so every interval has the six neighbours Sprague's formula needs.
std::vector<double> SpragueExtended(std::span<const double> p) {
  const size_t n = p.size();
  static constexpr std::array<std::array<double, 6>, 4> kC = {{
      {884, -1960, 3033, -2648, 1080, -180},
      {508, -540, 488, -367, 144, -24},
      {-24, 144, -367, 488, -540, 508},
      {-180, 1080, -2648, 3033, -1960, 884},
  }};
  std::vector<double> e(n + 4);
  for (size_t i = 0; i < n; ++i) e[i + 2] = p[i];
  double l2 = 0, l1 = 0, r1 = 0, r2 = 0;
  for (size_t k = 0; k < 6; ++k) {
    l2 += kC[0][k] * p[k];
    l1 += kC[1][k] * p[k];
    r1 += kC[2][k] * p[n - 6 + k];
    r2 += kC[3][k] * p[n - 6 + k];
  }
  e[0] = l2 / 209.0;
  e[1] = l1 / 209.0;
  e[n + 2] = r1 / 209.0;
  e[n + 3] = r2 / 209.0;
  return e;
}

// Sprague (1880) quintic on the interval [p0, p1] at fraction x in [0, 1], from the six
// points p-2..p3 (CIE 167:2005 eq. for the coefficients a0..a5, each /24).
double SpragueAt(const double* p, double x) {
  const double pm2 = p[0], pm1 = p[1], p0 = p[2], p1 = p[3], p2 = p[4], p3 = p[5];
  const double a0 = p0;
  const double a1 = (2 * pm2 - 16 * pm1 + 16 * p1 - 2 * p2) / 24;
  const double a2 = (-pm2 + 16 * pm1 - 30 * p0 + 16 * p1 - p2) / 24;
  const double a3 = (-9 * pm2 + 39 * pm1 - 70 * p0 + 66 * p1 - 33 * p2 + 7 * p3) / 24;
  const double a4 = (13 * pm2 - 64 * pm1 + 126 * p0 - 124 * p1 + 61 * p2 - 12 * p3) / 24;
  const double a5 = (-5 * pm2 + 25 * pm1 - 50 * p0 + 50 * p1 - 25 * p2 + 5 * p3) / 24;
  return a0 + x * (a1 + x * (a2 + x * (a3 + x * (a4 + x * a5))));
}

Status Validate(std::span<const double> wl, std::span<const double> v, std::string_view where) {
  if (wl.size() != v.size()) {
    return MakeError(ErrorCode::kInvalidArgument,
                     fmt::format("{} wavelengths but {} values", wl.size(), v.size()),
                     std::string(where));
  }
  if (wl.size() < 2) {
    return MakeError(ErrorCode::kInvalidArgument,
                     fmt::format("{} samples; a spectrum needs at least 2", wl.size()),
                     std::string(where));
  }
  for (size_t i = 0; i < wl.size(); ++i) {
    if (!std::isfinite(wl[i]) || !std::isfinite(v[i])) {
      return MakeError(ErrorCode::kInvalidArgument,
                       fmt::format("sample {} is not finite (wavelength {}, value {})", i,
                                   wl[i], v[i]),
                       std::string(where));
    }
    if (i > 0 && !(wl[i] > wl[i - 1])) {
      return MakeError(ErrorCode::kInvalidArgument,
                       fmt::format("wavelengths not strictly increasing: {} after {}",
                                   Nm(wl[i]), Nm(wl[i - 1])),
                       std::string(where));
    }
  }
  return OkStatus();
}

}  // namespace

std::vector<double> GridWavelengthsNm(const SpectralGrid& grid) {
  std::vector<double> out(static_cast<size_t>(grid.count));
  for (int i = 0; i < grid.count; ++i) out[static_cast<size_t>(i)] = grid.WavelengthNm(i);
  return out;
}

Result<std::vector<double>> Resample(std::span<const double> wl, std::span<const double> v,
                                     std::span<const double> target_nm, std::string_view where,
                                     const ResampleOptions& options) {
  IMPASTO_RETURN_IF_ERROR(Validate(wl, v, where));
  const double lo = wl.front(), hi = wl.back();
  const bool sprague = IsUniform(wl) && wl.size() >= kSpragueMinSamples;
  std::vector<double> ext;
  if (sprague) ext = SpragueExtended(v);
  const double step = wl[1] - wl[0];

  std::vector<double> out;
  out.reserve(target_nm.size());
  size_t j = 0;  // source interval [j, j+1] holding the current target; targets may be unsorted
  for (double t : target_nm) {
    if (!std::isfinite(t)) {
      return MakeError(ErrorCode::kInvalidArgument, "target wavelength is not finite",
                       std::string(where));
    }
    if (t < lo - kSameWavelengthNm || t > hi + kSameWavelengthNm) {
      const double gap = t < lo ? lo - t : t - hi;
      if (options.out_of_range == OutOfRange::kHoldEnds && gap <= options.max_hold_nm) {
        out.push_back(t < lo ? v.front() : v.back());
        continue;
      }
      return MakeError(
          ErrorCode::kOutOfRange,
          fmt::format("grid {}-{} does not cover {} (needed for 400-700 nm){}", Nm(lo), Nm(hi),
                      Nm(t),
                      options.out_of_range == OutOfRange::kHoldEnds
                          ? fmt::format("; the gap of {} exceeds the {} allowed to hold ends",
                                        Nm(gap), Nm(options.max_hold_nm))
                          : std::string()),
          std::string(where));
    }
    if (j >= wl.size() - 1 || t < wl[j] - kSameWavelengthNm) j = 0;
    while (j + 1 < wl.size() - 1 && t > wl[j + 1] + kSameWavelengthNm) ++j;
    if (std::abs(t - wl[j]) <= kSameWavelengthNm) {
      out.push_back(v[j]);
    } else if (std::abs(t - wl[j + 1]) <= kSameWavelengthNm) {
      out.push_back(v[j + 1]);
    } else if (sprague) {
      out.push_back(SpragueAt(&ext[j], (t - wl[j]) / step));  // ext[j] is p-2 of interval j
    } else {
      const double x = (t - wl[j]) / (wl[j + 1] - wl[j]);
      out.push_back(v[j] + x * (v[j + 1] - v[j]));
    }
  }
  return out;
}

Result<Spectrum> ResampleToCanonical(std::span<const double> wavelengths_nm,
                                     std::span<const double> values, std::string_view where,
                                     const ResampleOptions& options) {
  static const std::vector<double> kCanonical = GridWavelengthsNm(kCanonicalGrid);
  IMPASTO_ASSIGN_OR_RETURN(std::vector<double> out,
                           Resample(wavelengths_nm, values, kCanonical, where, options));
  Spectrum s;
  for (int i = 0; i < kNumSamples; ++i) s[i] = out[static_cast<size_t>(i)];
  return s;
}

Result<std::vector<double>> ResampleFromCanonical(const Spectrum& spectrum,
                                                  std::span<const double> target_nm,
                                                  const ResampleOptions& options) {
  static const std::vector<double> kCanonical = GridWavelengthsNm(kCanonicalGrid);
  return Resample(kCanonical, spectrum.values(), target_nm, "canonical spectrum", options);
}

}  // namespace impasto::spectral
