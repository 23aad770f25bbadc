// Illuminants from a correlated colour temperature: Planck's law and the CIE daylight series.
#include <cassert>
#include <cmath>

#include <fmt/format.h>

#include "spectral/colour.h"
#include "spectral/data_files.h"

namespace impasto::spectral {
namespace {

// Second radiation constant c2 = hc/k, CODATA 2018 (exact since the 2019 SI: h, c, k fixed).
constexpr double kC2_m_K = 1.4387769e-2;
constexpr double kNormNm = 560.0;
constexpr int kNormIndex = static_cast<int>((kNormNm - kStartNm) / kStepNm);  // 32
static_assert(kStartNm + kNormIndex * kStepNm == kNormNm);

// CIE 15:2004 §3.1: the daylight locus is defined for 4000-25000 K.
constexpr double kDaylightMinK = 4000.0;
constexpr double kDaylightMaxK = 25000.0;

struct DaylightBasis {
  Spectrum s0, s1, s2;
};

Result<DaylightBasis> LoadDaylightBasis() {
  IMPASTO_ASSIGN_OR_RETURN(SpectralTable table,
                           LoadLibraryTable("illuminants/D_series_basis.csv"));
  DaylightBasis b;
  IMPASTO_ASSIGN_OR_RETURN(const Spectrum* s0, table.Find("S0"));
  IMPASTO_ASSIGN_OR_RETURN(const Spectrum* s1, table.Find("S1"));
  IMPASTO_ASSIGN_OR_RETURN(const Spectrum* s2, table.Find("S2"));
  b.s0 = *s0;
  b.s1 = *s1;
  b.s2 = *s2;
  return b;
}

}  // namespace

Spectrum Planck(double cct_k) {
  assert(cct_k > 0 && std::isfinite(cct_k));
  if (!(cct_k > 0) || !std::isfinite(cct_k)) return Spectrum();
  // M(λ) ∝ λ^-5 / (exp(c2/λT) - 1).  The ratio to 560 nm is formed as
  // (560/λ)^5 · exp(u560 - uλ) · (1 - e^-u560) / (1 - e^-uλ), u = c2/(λT), which neither
  // overflows at low T (u ~ 1e3) nor loses digits at high T (expm1 for small u).
  auto u = [cct_k](double wl_nm) { return kC2_m_K / (wl_nm * 1e-9 * cct_k); };
  const double u_ref = u(kNormNm);
  Spectrum s;
  for (int i = 0; i < kNumSamples; ++i) {
    const double wl = kCanonicalGrid.WavelengthNm(i);
    const double ui = u(wl);
    s[i] = std::pow(kNormNm / wl, 5) * std::exp(u_ref - ui) * (-std::expm1(-u_ref)) /
           (-std::expm1(-ui));
  }
  s[kNormIndex] = 1.0;
  return s;
}

Result<Spectrum> DaylightFromCct(double cct_k) {
  if (!(cct_k >= kDaylightMinK && cct_k <= kDaylightMaxK)) {
    return MakeError(ErrorCode::kOutOfRange,
                     fmt::format("CCT {} K is outside the CIE daylight locus, {}-{} K "
                                 "(CIE 15:2004 §3.1)",
                                 cct_k, kDaylightMinK, kDaylightMaxK),
                     "cct_k");
  }
  // The basis is loaded once; it is immutable afterwards (a load error is kept and returned).
  static const Result<DaylightBasis> kBasis = LoadDaylightBasis();
  if (!kBasis.ok()) return kBasis.error();
  const double t = cct_k, t2 = t * t, t3 = t2 * t;
  // CIE 15:2004 eqs 3.3 (x_D for 4000-7000 K and 7000-25000 K) and 3.4 (y_D).
  const double xd = t <= 7000.0
                        ? -4.6070e9 / t3 + 2.9678e6 / t2 + 0.09911e3 / t + 0.244063
                        : -2.0064e9 / t3 + 1.9018e6 / t2 + 0.24748e3 / t + 0.237040;
  const double yd = -3.000 * xd * xd + 2.870 * xd - 0.275;
  // Eqs 3.5-3.6.  M1 and M2 are rounded to 3 decimals as CIE 15:2004 §3.1 directs, which is
  // how the published D65/D50 tables were produced.
  const double m = 0.0241 + 0.2562 * xd - 0.7341 * yd;
  const double m1 = std::round(1000.0 * (-1.3515 - 1.7703 * xd + 5.9114 * yd) / m) / 1000.0;
  const double m2 = std::round(1000.0 * (0.0300 - 31.4424 * xd + 30.0717 * yd) / m) / 1000.0;
  // S0(560) = 100 and S1(560) = S2(560) = 0, so the result is already 100 at 560 nm.
  return kBasis->s0 + m1 * kBasis->s1 + m2 * kBasis->s2;
}

}  // namespace impasto::spectral
