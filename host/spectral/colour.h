// Colorimetry: XYZ, xyY, CIELAB, CIEDE2000, RGB encodings, chromatic adaptation, and
// illuminants from a correlated colour temperature.  Knows nothing of images.
#pragma once

#include <Eigen/Core>

#include "common/result.h"
#include "spectral/library.h"
#include "spectral/spectrum.h"

namespace impasto::spectral {

using Xyz = Eigen::Vector3d;  // CIE XYZ, Y of the reference white = 1 unless said otherwise
using Lab = Eigen::Vector3d;  // CIELAB L*, a*, b*
using Rgb = Eigen::Vector3d;

// XYZ of a stimulus (radiance-like spectrum) with k such that the perfect diffuser under
// `illuminant` has Y = 1: X = k Σ φ(λ) x̄(λ) Δλ, k = 1 / Σ E(λ) ȳ(λ) Δλ (CIE 15:2004 §7.1).
Xyz StimulusToXyz(const Spectrum& stimulus, const Spectrum& illuminant, const Cmfs& cmfs);
// XYZ of a reflectance under an illuminant (stimulus = R·E), white Y = 1.
Xyz ReflectanceToXyz(const Spectrum& reflectance, const Spectrum& illuminant, const Cmfs& cmfs);
// XYZ of the illuminant itself (the perfect diffuser), Y = 1.
Xyz WhitePoint(const Spectrum& illuminant, const Cmfs& cmfs);

// Standard white points (CIE 15:2004 Table T.3, 2° observer), Y = 1.
Xyz WhiteD65();
Xyz WhiteD50();

Eigen::Vector3d XyzToXyy(const Xyz& xyz);  // (x, y, Y); black maps to the D65 chromaticity
Xyz XyyToXyz(const Eigen::Vector3d& xyy);

// CIELAB relative to `white` (CIE 15:2004 §8.2.1), and its inverse.
Lab XyzToLab(const Xyz& xyz, const Xyz& white);
Xyz LabToXyz(const Lab& lab, const Xyz& white);

// CIEDE2000 colour difference (Sharma, Wu, Dalal 2005), parametric factors kL = kC = kH = 1.
double DeltaE2000(const Lab& lab1, const Lab& lab2);

// Display RGB spaces (all D65-white).  Linear values; encoding is separate.
enum class RgbSpace {
  kSrgb,         // IEC 61966-2-1 primaries, sRGB transfer
  kDisplayP3,    // SMPTE EG 432-1 primaries, sRGB transfer
  kLinearRec709, // sRGB/Rec. 709 primaries, no transfer (linear)
};
Eigen::Matrix3d XyzToRgbMatrix(RgbSpace space);  // linear RGB = M · XYZ (white Y = 1 → 1,1,1)
Eigen::Matrix3d RgbToXyzMatrix(RgbSpace space);
Rgb XyzToLinearRgb(const Xyz& xyz, RgbSpace space);

// The sRGB transfer function (IEC 61966-2-1), also used by Display P3.  Decoding an encoded
// value v in [0,1]; encoding is its exact inverse.  Values outside [0,1] are mirrored
// (sign-preserving), not clamped; clamping is the caller's choice at quantisation.
double SrgbEncode(double linear);
double SrgbDecode(double encoded);

// Chromatic adaptation from `source_white` to `destination_white` (von Kries in the cone
// space of the transform): Bradford (Lam 1985, ICC v4) or CAT16 (Li et al. 2017), full
// adaptation (D = 1).
enum class Cat { kBradford, kCat16 };
Eigen::Matrix3d AdaptationMatrix(const Xyz& source_white, const Xyz& destination_white, Cat cat);

// Planck's law (CODATA 2018 c2 = 1.4387769e-2 m·K), relative, normalised to 1 at 560 nm.
Spectrum Planck(double cct_k);
// CIE daylight illuminant from a CCT in 4000-25000 K (CIE 15:2004 §3.1, eqs 3.3-3.6, using
// the S0, S1, S2 table in calibration/data), normalised to 100 at 560 nm.
Result<Spectrum> DaylightFromCct(double cct_k);

}  // namespace impasto::spectral
