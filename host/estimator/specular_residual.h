// The residual of eq. (18) for Ceres: one transformed specular sample (φ, ρ_S) of eq. (17).
#pragma once

#include <ceres/ceres.h>

#include "render/reflection.h"

namespace impasto::estimator {

// r = ρ_S − β · D(φ, γ),  D(φ, γ) = exp(−ln2 · φ²/γ²)  (eqs 11, 18).
// Parameter layout: one block of 2 doubles, params[0] = γ (rad), params[1] = β (white-board
// units of eq. 17).  Observations φ (rad) and ρ_S are const members.  Weights for the
// even-density resampling and the robust loss are applied by the caller through the loss
// function, so the residual itself stays the paper's.
class SpecularLobeResidual {
 public:
  SpecularLobeResidual(double phi_rad, double rho_s) : phi_rad_(phi_rad), rho_s_(rho_s) {}

  template <typename T>
  bool operator()(const T* const gamma_beta, T* residual) const {
    const T& gamma = gamma_beta[0];
    const T& beta = gamma_beta[1];
    residual[0] = T(rho_s_) - beta * render::TsDistribution(T(phi_rad_), gamma);
    return true;
  }

  static ceres::CostFunction* Create(double phi_rad, double rho_s) {
    return new ceres::AutoDiffCostFunction<SpecularLobeResidual, 1, 2>(
        new SpecularLobeResidual(phi_rad, rho_s));
  }

 private:
  const double phi_rad_;
  const double rho_s_;
};

}  // namespace impasto::estimator
