// The camera sensor: expected electrons to code values, with photon shot noise (Poisson in
// electrons), read noise (Gaussian in electrons), an optional soft knee below full well,
// clipping at saturation and quantisation to the ADC depth (EMVA 1288 linear camera model).
#pragma once

#include <cstdint>

#include "sim/rng.h"
#include "sim/scene.h"

namespace impasto::sim {

class SensorModel {
 public:
  explicit SensorModel(const SensorConfig& config);

  double black_dn() const { return black_dn_; }
  double white_dn() const { return white_dn_; }
  double gain_e_per_dn() const { return gain_; }
  double full_well_e() const { return config_.full_well_e; }
  const SensorConfig& config() const { return config_; }

  // The noise-free code value of `electrons` (linear, unclipped, not quantised): what the
  // truth's clean frames hold.
  double CleanDn(double electrons) const { return black_dn_ + electrons / gain_; }
  // The response before noise: identity up to knee·full well, then the quadratic
  // compression e' = k + (F−k)(x − x²/4), x = (e−k)/(F−k), reaching F at x = 2.
  double Response(double electrons) const;
  // One captured code value.
  uint16_t Capture(double expected_electrons, Rng& rng) const;
  // Code value at which the response departs from linear by `fraction` (e.g. 0.01).
  double LinearityLimitDn(double fraction) const;

 private:
  SensorConfig config_;
  double black_dn_;
  double white_dn_;
  double gain_;
  double knee_e_;
};

}  // namespace impasto::sim
