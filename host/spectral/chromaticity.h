// More colorimetry a colour scientist expects next to colour.h: cylindrical CIELAB, the 1976
// colour difference, the CIE 1976 UCS chromaticity, and a CCT estimate from chromaticity.
#pragma once

#include <Eigen/Core>

#include "spectral/colour.h"

namespace impasto::spectral {

// CIE 15:2004 §8.2.1.2: C*ab = √(a*² + b*²), h_ab = atan2(b*, a*) in degrees, [0, 360).
// Achromatic colours (a* = b* = 0) get hue 0.
Eigen::Vector3d LabToLch(const Lab& lab);  // (L*, C*ab, h_ab in degrees)
Lab LchToLab(const Eigen::Vector3d& lch);

// CIE 1976 ΔE*ab: the Euclidean distance in CIELAB (CIE 15:2004 §8.2.1.3).
double DeltaE1976(const Lab& lab1, const Lab& lab2);

// CIE 1976 UCS (u', v') = (4X, 9Y) / (X + 15Y + 3Z) (CIE 15:2004 §8.1).  Black maps to the
// chromaticity of the D65 white.
Eigen::Vector2d XyzToUvPrime(const Xyz& xyz);

// McCamy (1992) cubic approximation of the CCT from (x, y), Color Res. Appl. 17(2) 142-144:
// n = (x - 0.3320) / (0.1858 - y), CCT = 449 n³ + 3525 n² + 6823.3 n + 5520.33.  Within about
// 2 K of the exact CCT for 2856-6504 K near the Planckian locus; an estimate, for reporting a
// lamp, not for colorimetric work.  Errors for y = 0.1858 (the formula's pole) and non-finite
// input.
Result<double> CctFromXyMcCamy(double x, double y);

}  // namespace impasto::spectral
