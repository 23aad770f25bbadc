// A spectrum on the canonical grid (400-700 nm / 5 nm), and the paper's integrals.
#pragma once

#include <array>
#include <span>
#include <string_view>

#include "common/result.h"
#include "spectral/grid.h"

namespace impasto::spectral {

class Spectrum {
 public:
  using Samples = std::array<double, kNumSamples>;

  Spectrum() { values_.fill(0.0); }
  explicit Spectrum(const Samples& values) : values_(values) {}
  static Spectrum Constant(double value);

  double operator[](int i) const { return values_[static_cast<size_t>(i)]; }
  double& operator[](int i) { return values_[static_cast<size_t>(i)]; }
  const Samples& values() const { return values_; }
  static constexpr int size() { return kNumSamples; }

  Spectrum& operator+=(const Spectrum& o);
  Spectrum& operator-=(const Spectrum& o);
  Spectrum& operator*=(const Spectrum& o);  // elementwise
  Spectrum& operator*=(double s);
  double Max() const;
  double Min() const;
  bool AllFinite() const;

 private:
  Samples values_;
};

Spectrum operator+(Spectrum a, const Spectrum& b);
Spectrum operator-(Spectrum a, const Spectrum& b);
Spectrum operator*(Spectrum a, const Spectrum& b);  // elementwise
Spectrum operator*(Spectrum a, double s);
Spectrum operator*(double s, Spectrum a);

// The paper writes every camera and colour output as an integral over 400-700 nm (eqs 1, 7,
// 14, 19) evaluated as a sum over the grid: Σ_λ a(λ) b(λ) Δλ with Δλ = 5 nm.
double Integrate(const Spectrum& a, const Spectrum& b);
double Integrate(const Spectrum& a, const Spectrum& b, const Spectrum& c);

// What to do where the canonical grid reaches outside the source's wavelength range.
enum class OutOfRange {
  kError,     // the default: a table that does not cover 400-700 nm is an error
  kHoldEnds,  // repeat the end values (CIE 15:2004 §7.2.2.1 recommendation for short gaps),
              // allowed only for gaps up to `max_hold_nm`
};

struct ResampleOptions {
  OutOfRange out_of_range = OutOfRange::kError;
  double max_hold_nm = 10.0;
};

// Resamples samples given at strictly increasing wavelengths (any grid, uniform or not) onto
// the canonical grid.  `where` names the source (file:line or field) for error messages.
// Interpolation: see resample.cpp (documented there and in README of calibration/data).
Result<Spectrum> ResampleToCanonical(std::span<const double> wavelengths_nm,
                                     std::span<const double> values, std::string_view where,
                                     const ResampleOptions& options = {});

}  // namespace impasto::spectral
