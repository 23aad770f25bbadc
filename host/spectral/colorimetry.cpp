// XYZ, xyY, CIELAB and LCh, u'v' (CIE 15:2004 §7.1, §7.3, §8.1, §8.2.1), McCamy CCT, and
// CIEDE2000.
#include <algorithm>
#include <cassert>
#include <cmath>
#include <numbers>

#include <fmt/format.h>

#include "spectral/chromaticity.h"
#include "spectral/colour.h"

namespace impasto::spectral {
namespace {

// CIE 15:2004 §8.2.1 written with exact fractions (as CIE 15:2018 prints them): the cube root applies
// above (24/116)^3 = 216/24389 ≈ 0.008856; below it the tangent line (841/108) t + 16/116.
constexpr double kLabEpsilon = 216.0 / 24389.0;
constexpr double kLabSlope = 841.0 / 108.0;
constexpr double kLabOffset = 16.0 / 116.0;
constexpr double kLabFInvKnee = 24.0 / 116.0;
constexpr double kDegPerRad = 180.0 / std::numbers::pi;

double LabF(double t) { return t > kLabEpsilon ? std::cbrt(t) : kLabSlope * t + kLabOffset; }
double LabFInv(double f) { return f > kLabFInvKnee ? f * f * f : (f - kLabOffset) / kLabSlope; }

bool ValidWhite(const Xyz& white) {
  return white.allFinite() && white.x() > 0 && white.y() > 0 && white.z() > 0;
}

}  // namespace

Xyz StimulusToXyz(const Spectrum& stimulus, const Spectrum& illuminant, const Cmfs& cmfs) {
  const double norm = Integrate(illuminant, cmfs.y);
  // A zero (or non-finite) illuminant leaves k undefined: that is a caller bug, and no NaN may
  // leave the library, so release builds give black.
  assert(norm > 0 && std::isfinite(norm));
  if (!(norm > 0) || !std::isfinite(norm)) return Xyz::Zero();
  const double k = 1.0 / norm;
  return Xyz(k * Integrate(stimulus, cmfs.x), k * Integrate(stimulus, cmfs.y),
             k * Integrate(stimulus, cmfs.z));
}

Xyz ReflectanceToXyz(const Spectrum& reflectance, const Spectrum& illuminant, const Cmfs& cmfs) {
  return StimulusToXyz(reflectance * illuminant, illuminant, cmfs);
}

Xyz WhitePoint(const Spectrum& illuminant, const Cmfs& cmfs) {
  return StimulusToXyz(illuminant, illuminant, cmfs);
}

// CIE 15:2004 Table T.3, 2° observer: D65 (95.047, 100.000, 108.883), D50 (96.422, 100.000,
// 82.521), scaled to Y = 1.
Xyz WhiteD65() { return Xyz(0.95047, 1.0, 1.08883); }
Xyz WhiteD50() { return Xyz(0.96422, 1.0, 0.82521); }

Eigen::Vector3d XyzToXyy(const Xyz& xyz) {
  const double sum = xyz.sum();
  if (!(std::abs(sum) > 0) || !std::isfinite(sum)) {
    // Black has no chromaticity; the D65 one keeps downstream code (and plots) finite.
    const Xyz w = WhiteD65();
    return Eigen::Vector3d(w.x() / w.sum(), w.y() / w.sum(), 0.0);
  }
  return Eigen::Vector3d(xyz.x() / sum, xyz.y() / sum, xyz.y());
}

Xyz XyyToXyz(const Eigen::Vector3d& xyy) {
  const double x = xyy[0], y = xyy[1], big_y = xyy[2];
  // y = 0 is the alychne: only black lies there.
  if (!(std::abs(y) > 0) || !std::isfinite(y)) return Xyz::Zero();
  return Xyz(x * big_y / y, big_y, (1.0 - x - y) * big_y / y);
}

Lab XyzToLab(const Xyz& xyz, const Xyz& white) {
  assert(ValidWhite(white));
  if (!ValidWhite(white)) return Lab::Zero();
  const double fx = LabF(xyz.x() / white.x());
  const double fy = LabF(xyz.y() / white.y());
  const double fz = LabF(xyz.z() / white.z());
  return Lab(116.0 * fy - 16.0, 500.0 * (fx - fy), 200.0 * (fy - fz));
}

Xyz LabToXyz(const Lab& lab, const Xyz& white) {
  assert(ValidWhite(white));
  if (!ValidWhite(white)) return Xyz::Zero();
  const double fy = (lab[0] + 16.0) / 116.0;
  const double fx = fy + lab[1] / 500.0;
  const double fz = fy - lab[2] / 200.0;
  return Xyz(white.x() * LabFInv(fx), white.y() * LabFInv(fy), white.z() * LabFInv(fz));
}

Eigen::Vector3d LabToLch(const Lab& lab) {
  const double c = std::hypot(lab[1], lab[2]);
  double h = (lab[1] == 0.0 && lab[2] == 0.0) ? 0.0 : std::atan2(lab[2], lab[1]) * kDegPerRad;
  if (h < 0) h += 360.0;
  return Eigen::Vector3d(lab[0], c, h);
}

Lab LchToLab(const Eigen::Vector3d& lch) {
  const double h_rad = lch[2] / kDegPerRad;
  return Lab(lch[0], lch[1] * std::cos(h_rad), lch[1] * std::sin(h_rad));
}

double DeltaE1976(const Lab& lab1, const Lab& lab2) { return (lab1 - lab2).norm(); }

Eigen::Vector2d XyzToUvPrime(const Xyz& xyz) {
  double d = xyz.x() + 15.0 * xyz.y() + 3.0 * xyz.z();
  Xyz v = xyz;
  if (!(std::abs(d) > 0) || !std::isfinite(d)) {
    v = WhiteD65();
    d = v.x() + 15.0 * v.y() + 3.0 * v.z();
  }
  return Eigen::Vector2d(4.0 * v.x() / d, 9.0 * v.y() / d);
}

Result<double> CctFromXyMcCamy(double x, double y) {
  // The epicentre of McCamy's isotemperature lines; y at it is a pole of n.
  constexpr double kXe = 0.3320, kYe = 0.1858;
  if (!std::isfinite(x) || !std::isfinite(y) || std::abs(kYe - y) < 1e-9) {
    return MakeError(ErrorCode::kNumerical,
                     fmt::format("no McCamy CCT for chromaticity ({}, {})", x, y), "xy");
  }
  const double n = (x - kXe) / (kYe - y);
  return ((449.0 * n + 3525.0) * n + 6823.3) * n + 5520.33;
}

// CIEDE2000 (CIE 142:2001), written from Sharma, Wu & Dalal (2005) eqs 1-22, kL = kC = kH = 1.
namespace {

constexpr double kPow25To7 = 6103515625.0;  // 25^7 (eqs 4 and 19)
// Hue differences within this of 180° are treated as exactly 180°.  The branch in eqs 10 and
// 14 flips there, and atan2's last-bit rounding decides which side a pair that is exactly
// 180° apart lands on (pair 14 of Sharma's Table 1 sits on it); the paper's value takes the
// |Δh| <= 180° branch, so ties go that way.  1e-9° is far above atan2's rounding (~1e-14°).
constexpr double kHueTieDeg = 1e-9;

double HueDeg(double b, double a_prime) {
  if (a_prime == 0.0 && b == 0.0) return 0.0;  // eq 7: achromatic hue is 0
  double h = std::atan2(b, a_prime) * kDegPerRad;
  if (h < 0) h += 360.0;
  return h;
}

double CosDeg(double deg) { return std::cos(deg / kDegPerRad); }
double SinDeg(double deg) { return std::sin(deg / kDegPerRad); }

}  // namespace

double DeltaE2000(const Lab& lab1, const Lab& lab2) {
  const double l1 = lab1[0], a1 = lab1[1], b1 = lab1[2];
  const double l2 = lab2[0], a2 = lab2[1], b2 = lab2[2];
  // eqs 2-7
  const double c1 = std::hypot(a1, b1), c2 = std::hypot(a2, b2);
  const double c_bar = 0.5 * (c1 + c2);
  const double c_bar7 = std::pow(c_bar, 7);
  const double g = 0.5 * (1.0 - std::sqrt(c_bar7 / (c_bar7 + kPow25To7)));
  const double a1p = (1.0 + g) * a1, a2p = (1.0 + g) * a2;
  const double c1p = std::hypot(a1p, b1), c2p = std::hypot(a2p, b2);
  const double h1p = HueDeg(b1, a1p), h2p = HueDeg(b2, a2p);
  // eqs 8-12
  const double dlp = l2 - l1;
  const double dcp = c2p - c1p;
  const double cc = c1p * c2p;
  double dhp = 0.0;
  if (cc != 0.0) {
    dhp = h2p - h1p;
    if (dhp > 180.0 + kHueTieDeg) {
      dhp -= 360.0;
    } else if (dhp < -180.0 - kHueTieDeg) {
      dhp += 360.0;
    }
  }
  const double d_big_hp = 2.0 * std::sqrt(cc) * SinDeg(0.5 * dhp);
  // eqs 13-14
  const double lp_bar = 0.5 * (l1 + l2);
  const double cp_bar = 0.5 * (c1p + c2p);
  double hp_bar = h1p + h2p;
  if (cc != 0.0) {
    if (std::abs(h1p - h2p) <= 180.0 + kHueTieDeg) {
      hp_bar *= 0.5;
    } else if (h1p + h2p < 360.0) {
      hp_bar = 0.5 * (hp_bar + 360.0);
    } else {
      hp_bar = 0.5 * (hp_bar - 360.0);
    }
  }
  // eqs 15-22
  const double t = 1.0 - 0.17 * CosDeg(hp_bar - 30.0) + 0.24 * CosDeg(2.0 * hp_bar) +
                   0.32 * CosDeg(3.0 * hp_bar + 6.0) - 0.20 * CosDeg(4.0 * hp_bar - 63.0);
  const double d_theta = 30.0 * std::exp(-std::pow((hp_bar - 275.0) / 25.0, 2));
  const double cp_bar7 = std::pow(cp_bar, 7);
  const double r_c = 2.0 * std::sqrt(cp_bar7 / (cp_bar7 + kPow25To7));
  const double l50 = (lp_bar - 50.0) * (lp_bar - 50.0);
  const double s_l = 1.0 + 0.015 * l50 / std::sqrt(20.0 + l50);
  const double s_c = 1.0 + 0.045 * cp_bar;
  const double s_h = 1.0 + 0.015 * cp_bar * t;
  const double r_t = -SinDeg(2.0 * d_theta) * r_c;
  const double tl = dlp / s_l, tc = dcp / s_c, th = d_big_hp / s_h;
  const double sum = tl * tl + tc * tc + th * th + r_t * tc * th;
  // The sum is a positive-definite form for |R_T| < 2; guard rounding below zero.
  return std::sqrt(std::max(sum, 0.0));
}

}  // namespace impasto::spectral
