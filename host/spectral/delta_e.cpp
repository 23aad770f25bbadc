// CIEDE2000 (CIE 142:2001), written from Sharma, Wu & Dalal (2005) eqs 1-22, kL = kC = kH = 1.
#include <algorithm>
#include <cmath>
#include <numbers>

#include "spectral/colour.h"

namespace impasto::spectral {
namespace {

constexpr double kDegPerRad = 180.0 / std::numbers::pi;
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
