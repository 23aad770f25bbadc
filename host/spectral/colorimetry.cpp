// XYZ, xyY and CIELAB (CIE 15:2004 §7.1, §7.3, §8.2.1).
#include <cassert>
#include <cmath>

#include "spectral/colour.h"

namespace impasto::spectral {
namespace {

// CIE 15:2004 §8.2.1 with the exact fractions of CIE 15:2018 eq. 8.14: the cube root applies
// above (24/116)^3 = 216/24389 ≈ 0.008856; below it the tangent line (841/108) t + 16/116.
constexpr double kLabEpsilon = 216.0 / 24389.0;
constexpr double kLabSlope = 841.0 / 108.0;
constexpr double kLabOffset = 16.0 / 116.0;
constexpr double kLabFInvKnee = 24.0 / 116.0;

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

}  // namespace impasto::spectral
