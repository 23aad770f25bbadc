#include "sim/sensor.h"

#include <algorithm>
#include <cmath>

namespace impasto::sim {

SensorModel::SensorModel(const SensorConfig& config)
    : config_(config),
      black_dn_(config.BlackLevelDn()),
      white_dn_(config.WhiteLevelDn()),
      gain_(config.GainEPerDn()),
      knee_e_(std::clamp(config.knee_fraction, 0.0, 1.0) * config.full_well_e) {}

double SensorModel::Response(double e) const {
  const double fw = config_.full_well_e;
  if (e <= knee_e_) return e;
  const double span = fw - knee_e_;
  if (span <= 0.0) return fw;  // knee at full well: plain hard clip
  const double x = (e - knee_e_) / span;
  return x >= 2.0 ? fw : knee_e_ + span * (x - 0.25 * x * x);
}

uint16_t SensorModel::Capture(double expected_electrons, Rng& rng) const {
  double e = std::max(0.0, expected_electrons);
  const double read_e = config_.read_noise_e;
  // Fast path: in the normal regime of shot noise (rng.h) and 8σ below the knee, shot and
  // read noise are two independent Gaussians, i.e. one of variance μ + σ_r²; no clipping or
  // knee can be reached (8σ: probability < 1e-15).  Same distribution, half the draws.
  if (config_.shot_noise && e >= kPoissonNormalAbove &&
      e + 8.0 * std::sqrt(e) < knee_e_ && knee_e_ <= config_.full_well_e) {
    const double dn = black_dn_ + (e + std::sqrt(e + read_e * read_e) * rng.Normal()) / gain_;
    return static_cast<uint16_t>(std::clamp(std::nearbyint(dn), 0.0, white_dn_));
  }
  if (config_.shot_noise) e = static_cast<double>(rng.Poisson(e));
  // Saturation happens in the pixel well, before the read-out electronics add their noise.
  e = std::min(Response(e), config_.full_well_e);
  double dn = black_dn_ + e / gain_;
  if (read_e > 0.0) dn += rng.Normal() * read_e / gain_;
  // A full well reads as the white level whatever the read noise (the ADC clips).
  if (e >= config_.full_well_e) dn = white_dn_;
  return static_cast<uint16_t>(std::clamp(std::nearbyint(dn), 0.0, white_dn_));
}

double SensorModel::LinearityLimitDn(double fraction) const {
  const double fw = config_.full_well_e;
  const double span = fw - knee_e_;
  if (span <= 0.0) return white_dn_;
  // Relative deficit (e − R(e)) / e = span·x²/4 / (k + span·x) = fraction: solve the
  // quadratic span/4·x² − fraction·span·x − fraction·k = 0 for x ≥ 0.
  const double a = span / 4.0;
  const double b = -fraction * span;
  const double c = -fraction * knee_e_;
  const double x = (-b + std::sqrt(b * b - 4 * a * c)) / (2 * a);
  if (x >= 2.0) return white_dn_;
  return CleanDn(Response(knee_e_ + span * x));
}

}  // namespace impasto::sim
