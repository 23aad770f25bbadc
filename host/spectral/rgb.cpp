// Display RGB spaces, the sRGB transfer function, and von Kries chromatic adaptation.
#include <cassert>
#include <cmath>

#include <Eigen/LU>

#include "spectral/colour.h"

namespace impasto::spectral {
namespace {

struct Primaries {
  double rx, ry, gx, gy, bx, by;
};

// IEC 61966-2-1:1999 (the ITU-R BT.709 primaries) and SMPTE EG 432-1:2010
// (Display P3: DCI-P3 primaries with the D65 white).
constexpr Primaries kRec709{0.64, 0.33, 0.30, 0.60, 0.15, 0.06};
constexpr Primaries kP3{0.680, 0.320, 0.265, 0.690, 0.150, 0.060};
// Both specifications give D65 as x = 0.3127, y = 0.3290 (4 digits, not CIE 15's 5).
constexpr double kD65x = 0.3127, kD65y = 0.3290;

// sRGB transfer (IEC 61966-2-1:1999): linear below the knee, 2.4 power above.
constexpr double kSrgbLinearKnee = 0.0031308;
constexpr double kSrgbEncodedKnee = 0.04045;
constexpr double kSrgbSlope = 12.92;
constexpr double kSrgbA = 0.055;
constexpr double kSrgbGamma = 2.4;

// Bradford (Lam 1985; ICC.1:2010 Annex E) and CAT16 (Li et al. 2017, Color Res. Appl. 42(6)
// 703-718) cone-response matrices, rows = (rho, gamma, beta) from XYZ.
const Eigen::Matrix3d& ConeMatrix(Cat cat) {
  static const Eigen::Matrix3d kBradford = (Eigen::Matrix3d() << 0.8951, 0.2664, -0.1614,
                                            -0.7502, 1.7135, 0.0367, 0.0389, -0.0685, 1.0296)
                                               .finished();
  static const Eigen::Matrix3d kCat16 =
      (Eigen::Matrix3d() << 0.401288, 0.650173, -0.051461, -0.250268, 1.204414, 0.045854,
       -0.002079, 0.048952, 0.953127)
          .finished();
  return cat == Cat::kBradford ? kBradford : kCat16;
}

// RGB -> XYZ from chromaticities (SMPTE RP 177-1993): columns are the primaries' XYZ
// (Y = 1) scaled so that RGB = (1,1,1) gives the white with Y = 1.
Eigen::Matrix3d RgbToXyzFromPrimaries(const Primaries& p) {
  auto column = [](double x, double y) { return Eigen::Vector3d(x / y, 1.0, (1 - x - y) / y); };
  Eigen::Matrix3d m;
  m.col(0) = column(p.rx, p.ry);
  m.col(1) = column(p.gx, p.gy);
  m.col(2) = column(p.bx, p.by);
  const Eigen::Vector3d white = column(kD65x, kD65y);
  const Eigen::Vector3d scale = m.inverse() * white;
  return m * scale.asDiagonal();
}

}  // namespace

Eigen::Matrix3d RgbToXyzMatrix(RgbSpace space) {
  static const Eigen::Matrix3d kM709 = RgbToXyzFromPrimaries(kRec709);
  static const Eigen::Matrix3d kMP3 = RgbToXyzFromPrimaries(kP3);
  return space == RgbSpace::kDisplayP3 ? kMP3 : kM709;
}

Eigen::Matrix3d XyzToRgbMatrix(RgbSpace space) {
  static const Eigen::Matrix3d kM709 = RgbToXyzFromPrimaries(kRec709).inverse();
  static const Eigen::Matrix3d kMP3 = RgbToXyzFromPrimaries(kP3).inverse();
  return space == RgbSpace::kDisplayP3 ? kMP3 : kM709;
}

Rgb XyzToLinearRgb(const Xyz& xyz, RgbSpace space) { return XyzToRgbMatrix(space) * xyz; }

double SrgbEncode(double linear) {
  const double m = std::abs(linear);
  const double e = m <= kSrgbLinearKnee
                       ? kSrgbSlope * m
                       : (1.0 + kSrgbA) * std::pow(m, 1.0 / kSrgbGamma) - kSrgbA;
  return std::copysign(e, linear);
}

double SrgbDecode(double encoded) {
  const double m = std::abs(encoded);
  const double l = m <= kSrgbEncodedKnee ? m / kSrgbSlope
                                         : std::pow((m + kSrgbA) / (1.0 + kSrgbA), kSrgbGamma);
  return std::copysign(l, encoded);
}

// von Kries in the transform's cone space (Li et al. 2017, CAT16 at full adaptation D = 1):
// M = A^-1 · diag(A·w_dst / A·w_src) · A.
Eigen::Matrix3d AdaptationMatrix(const Xyz& source_white, const Xyz& destination_white,
                                 Cat cat) {
  const Eigen::Matrix3d& a = ConeMatrix(cat);
  const Eigen::Vector3d src = a * source_white;
  const Eigen::Vector3d dst = a * destination_white;
  // A white with a zero cone response cannot be adapted from; that is a caller bug.
  assert((src.array().abs() > 0).all() && src.allFinite() && dst.allFinite());
  if (!((src.array().abs() > 0).all() && src.allFinite() && dst.allFinite())) {
    return Eigen::Matrix3d::Identity();
  }
  const Eigen::Vector3d gain = dst.cwiseQuotient(src);
  return a.inverse() * gain.asDiagonal() * a;
}

}  // namespace impasto::spectral
