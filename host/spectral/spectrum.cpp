#include "spectral/spectrum.h"

#include <algorithm>
#include <cmath>

namespace impasto::spectral {

Spectrum Spectrum::Constant(double value) {
  Samples s;
  s.fill(value);
  return Spectrum(s);
}

Spectrum& Spectrum::operator+=(const Spectrum& o) {
  for (int i = 0; i < kNumSamples; ++i) (*this)[i] += o[i];
  return *this;
}

Spectrum& Spectrum::operator-=(const Spectrum& o) {
  for (int i = 0; i < kNumSamples; ++i) (*this)[i] -= o[i];
  return *this;
}

Spectrum& Spectrum::operator*=(const Spectrum& o) {
  for (int i = 0; i < kNumSamples; ++i) (*this)[i] *= o[i];
  return *this;
}

Spectrum& Spectrum::operator*=(double s) {
  for (double& v : values_) v *= s;
  return *this;
}

double Spectrum::Max() const { return *std::max_element(values_.begin(), values_.end()); }
double Spectrum::Min() const { return *std::min_element(values_.begin(), values_.end()); }

bool Spectrum::AllFinite() const {
  return std::all_of(values_.begin(), values_.end(), [](double v) { return std::isfinite(v); });
}

Spectrum operator+(Spectrum a, const Spectrum& b) { return a += b; }
Spectrum operator-(Spectrum a, const Spectrum& b) { return a -= b; }
Spectrum operator*(Spectrum a, const Spectrum& b) { return a *= b; }
Spectrum operator*(Spectrum a, double s) { return a *= s; }
Spectrum operator*(double s, Spectrum a) { return a *= s; }

// The paper's integrals (eqs 1, 7, 14, 19) as the plain sum CIE 15:2004 §7.1 prescribes for
// tabulated data: Σ a(λ) b(λ) Δλ over every grid point, no end-point halving (the CIE sums
// are rectangle rules; a trapezoid would differ by half the end samples).
double Integrate(const Spectrum& a, const Spectrum& b) {
  double sum = 0.0;
  for (int i = 0; i < kNumSamples; ++i) sum += a[i] * b[i];
  return sum * kStepNm;
}

double Integrate(const Spectrum& a, const Spectrum& b, const Spectrum& c) {
  double sum = 0.0;
  for (int i = 0; i < kNumSamples; ++i) sum += a[i] * b[i] * c[i];
  return sum * kStepNm;
}

}  // namespace impasto::spectral
