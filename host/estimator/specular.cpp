// Fitting the varnish lobe (γ, β) of eq. (10) to the highlights, METHOD.md §5.2 eqs (14)–(18).
#include "estimator/specular.h"

#include <algorithm>
#include <cmath>
#include <memory>
#include <vector>

#include <ceres/ceres.h>
#include <fmt/format.h>

#include "estimator/specular_residual.h"
#include "estimator/specular_samples.h"
#include "render/reflection.h"

namespace impasto::estimator {
namespace {

// The bounds on the roughness: below 0.005 rad (0.3°) the lobe is narrower than the
// normal field can resolve; above 1 rad it is no longer a highlight.
constexpr double kMinGammaRad = 0.005;
constexpr double kMaxGammaRad = 1.0;
// A fit ending this close to a bound has been stopped by it, not by the data.
constexpr double kBoundMargin = 1e-3;
// Fewer than this many distinct φ bins (or a φ span under kMinPhiSpanRad) cannot separate
// the width γ from the height β.
constexpr int kMinBins = 3;
constexpr double kMinPhiSpanRad = 0.01;
// Relative standard error of γ above which the fit is declined as undetermined (METHOD.md:
// without samples near the mirror direction γ is undetermined).
constexpr double kMaxGammaRelativeError = 0.25;
// Samples per φ bin handed to the least squares (bounds the fit's cost at ~4k residuals).
constexpr int kMaxPerBin = 64;
// Candidates beyond this are thinned by a regular stride before anything else: a million
// samples still put ~15k in each of 64 φ bins, far more than the 64 kept per bin, and keep
// the whole fit well under the 1 s for a painting.
constexpr size_t kMaxCandidates = 1'000'000;

SpecularFitResult Decline(SpecularFitResult r, std::string reason) {
  r.lobe.present = false;
  r.lobe.gamma_rad = 0.0;
  r.lobe.beta = 0.0;
  r.lobe.reason = std::move(reason);
  return r;
}

// Median absolute value (1.4826·MAD is the Gaussian σ), for the robust loss's scale.
double MedianAbs(std::vector<double> v) {
  if (v.empty()) return 0.0;
  for (double& x : v) x = std::abs(x);
  const size_t mid = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<long>(mid), v.end());
  return v[mid];
}

// Data-driven start: a straight line through (φ², ln ρ_S) of the bin representatives above
// a tenth of the peak gives ln β − (ln2/γ²) φ² (eq. 11 in log form); else β from the peak and
// γ from where the representatives first fall below half of it (γ is the HWHM).
void InitialGuess(const ResampledPoints& pts, double* gamma, double* beta) {
  const double peak = *std::max_element(pts.bin_rho_s.begin(), pts.bin_rho_s.end());
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  int n = 0;
  for (size_t i = 0; i < pts.bin_phi_rad.size(); ++i) {
    if (!(pts.bin_rho_s[i] > 0.1 * peak)) continue;
    const double x = pts.bin_phi_rad[i] * pts.bin_phi_rad[i], y = std::log(pts.bin_rho_s[i]);
    sx += x, sy += y, sxx += x * x, sxy += x * y, ++n;
  }
  const double det = n * sxx - sx * sx;
  if (n >= 3 && det > 0.0) {
    const double slope = (n * sxy - sx * sy) / det;
    const double icept = (sy - slope * sx) / n;
    if (slope < 0.0 && std::isfinite(icept)) {
      *gamma = std::sqrt(render::kLn2 / -slope);
      *beta = std::exp(icept);
      return;
    }
  }
  *beta = peak;
  for (size_t i = 0; i < pts.bin_phi_rad.size(); ++i) {
    if (pts.bin_rho_s[i] < 0.5 * peak) {
      *gamma = pts.bin_phi_rad[i];
      return;
    }
  }
}

// One Levenberg–Marquardt solve of eq. (18) with a Cauchy loss of scale `scale` (white units).
ceres::Solver::Summary SolveOnce(const ResampledPoints& pts, double scale, double* params) {
  ceres::Problem::Options problem_options;
  problem_options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  ceres::CauchyLoss cauchy(scale);
  std::vector<std::unique_ptr<ceres::ScaledLoss>> losses;
  for (size_t i = 0; i < pts.phi_rad.size(); ++i) {
    // The even-density weight multiplies the robustified squared residual: w·ρ(r²).
    losses.push_back(std::make_unique<ceres::ScaledLoss>(&cauchy, pts.weight[i],
                                                         ceres::DO_NOT_TAKE_OWNERSHIP));
    problem.AddResidualBlock(SpecularLobeResidual::Create(pts.phi_rad[i], pts.rho_s[i]),
                             losses.back().get(), params);
  }
  problem.SetParameterLowerBound(params, 0, kMinGammaRad);
  problem.SetParameterUpperBound(params, 0, kMaxGammaRad);
  problem.SetParameterLowerBound(params, 1, 1e-12);
  ceres::Solver::Options options;
  options.minimizer_type = ceres::TRUST_REGION;
  options.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  options.linear_solver_type = ceres::DENSE_QR;
  options.max_num_iterations = 200;
  // Tight tolerances: noise-free data must come back to 1e-6 relative.
  options.function_tolerance = 1e-16;
  options.gradient_tolerance = 1e-20;
  options.parameter_tolerance = 1e-14;
  options.num_threads = 1;
  options.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);
  return summary;
}

}  // namespace

Result<SpecularFitResult> FitSpecularLobe(const SpecularFitInput& input,
                                          const SpecularFitOptions& options) {
  if (input.normals == nullptr || input.normals->empty() || input.normals->channels() != 3) {
    return MakeError(ErrorCode::kInvalidArgument, "need a 3-channel normal field",
                     "SpecularFitInput.normals");
  }
  if (!std::isfinite(input.refractive_index) || input.refractive_index <= 1.0) {
    return MakeError(ErrorCode::kInvalidArgument,
                     fmt::format("refractive index {} must be finite and > 1 (a dielectric)",
                                 input.refractive_index),
                     "SpecularFitInput.refractive_index");
  }
  if (!input.view_direction.allFinite() || input.view_direction.norm() < 1e-12) {
    return MakeError(ErrorCode::kInvalidArgument, "view direction must be finite, non-zero",
                     "SpecularFitInput.view_direction");
  }
  if (options.phi_bins < kMinBins || options.phi_bins > 4096 || options.min_samples < 0 ||
      !(options.max_tilt_deg > 0.0 && options.max_tilt_deg <= 90.0) ||
      !std::isfinite(options.smoothing_sigma_px) || !(options.min_rho_s >= 0.0) ||
      !std::isfinite(options.initial_gamma_rad) || !std::isfinite(options.initial_beta)) {
    return MakeError(ErrorCode::kInvalidArgument,
                     fmt::format("need phi_bins in [{}, 4096], min_samples ≥ 0, max_tilt_deg in "
                                 "(0, 90], finite smoothing_sigma_px, min_rho_s ≥ 0",
                                 kMinBins),
                     "SpecularFitOptions");
  }
  std::vector<Eigen::Vector3d> lights;
  for (size_t j = 0; j < input.light_directions.size(); ++j) {
    const Eigen::Vector3d& l = input.light_directions[j];
    if (!l.allFinite() || l.norm() < 1e-12) {
      return MakeError(ErrorCode::kInvalidArgument, "light direction is not a finite non-zero "
                       "vector", fmt::format("light {}", j + 1));
    }
    lights.push_back(l.normalized());
  }
  const imaging::ImageF& normals = *input.normals;
  for (size_t k = 0; k < input.candidates.size(); ++k) {
    const SpecularCandidate& c = input.candidates[k];
    if (c.x < 0 || c.y < 0 || c.x >= normals.width() || c.y >= normals.height()) {
      return MakeError(ErrorCode::kOutOfRange,
                       fmt::format("pixel ({}, {}) outside the {}x{} normal field", c.x, c.y,
                                   normals.width(), normals.height()),
                       fmt::format("specular candidate {}", k));
    }
    if (c.light < 0 || static_cast<size_t>(c.light) >= lights.size()) {
      return MakeError(ErrorCode::kOutOfRange,
                       fmt::format("light index {} with {} lights", c.light, lights.size()),
                       fmt::format("specular candidate {}", k));
    }
    if (!c.light_direction.allFinite()) {
      return MakeError(ErrorCode::kInvalidArgument, "per-pixel light direction is not finite",
                       fmt::format("specular candidate {}", k));
    }
  }
  const Eigen::Vector3d view = input.view_direction.normalized();

  SpecularFitResult result;
  result.lobe.refractive_index = input.refractive_index;

  std::vector<SpecularCandidate> thinned;
  const std::vector<SpecularCandidate>* candidates = &input.candidates;
  if (input.candidates.size() > kMaxCandidates) {
    const size_t stride = (input.candidates.size() + kMaxCandidates - 1) / kMaxCandidates;
    for (size_t k = 0; k < input.candidates.size(); k += stride) {
      thinned.push_back(input.candidates[k]);
    }
    candidates = &thinned;
  }

  // §5.2: smooth the normal field in 2-D, drop normals tilted past 50°, then eq. (17).
  const std::vector<Eigen::Vector3d> smoothed =
      SmoothedNormalsAt(normals, *candidates, options.smoothing_sigma_px);
  const double min_cos_tilt = std::cos(options.max_tilt_deg * M_PI / 180.0);
  std::vector<TransformedSample> samples;
  samples.reserve(candidates->size());
  for (size_t k = 0; k < candidates->size(); ++k) {
    const Eigen::Vector3d& n = smoothed[k];
    if (n.squaredNorm() == 0.0 || n.dot(view) < min_cos_tilt) continue;
    const SpecularCandidate& c = (*candidates)[k];
    // Every usable sample enters the binning, faint ones too: the reliability threshold
    // min_rho_s is applied to each φ bin's median (see ResampleEvenly), so that the faint
    // majority of a far-tail bin outvotes the few outliers that rise above the threshold.
    const double intensity = SpecularIntensity(c.rho_s);
    // Near lamps: the direction at the pixel, not at the canvas centre (see SpecularCandidate).
    const double dir_norm = c.light_direction.norm();
    const Eigen::Vector3d l = dir_norm > 1e-6 ? Eigen::Vector3d(c.light_direction.cast<double>() / dir_norm)
                                              : lights[static_cast<size_t>(c.light)];
    TransformedSample s = TransformSpecularSample(n, l, view, intensity, input.refractive_index);
    if (s.usable) samples.push_back(s);
  }

  ResampledPoints pts = ResampleEvenly(samples, options.phi_bins, kMaxPerBin, options.min_rho_s);
  result.samples_used = pts.reliable_samples;
  if (result.samples_used < options.min_samples || pts.phi_rad.empty()) {
    return Decline(result, fmt::format("{} reliable highlight samples < min_samples {} (ρ_S ≥ "
                                       "{} white units, tilt ≤ {}°)",
                                       result.samples_used, options.min_samples,
                                       options.min_rho_s, options.max_tilt_deg));
  }
  const auto [phi_lo, phi_hi] = std::minmax_element(pts.phi_rad.begin(), pts.phi_rad.end());
  const double span = *phi_hi - *phi_lo;
  result.phi_rad = pts.bin_phi_rad;
  result.rho_s = pts.bin_rho_s;
  if (pts.bins_used < kMinBins || span < kMinPhiSpanRad) {
    return Decline(result, fmt::format("φ range too narrow to determine γ: {:.4f}–{:.4f} rad "
                                       "in {} bins", *phi_lo, *phi_hi, pts.bins_used));
  }

  double gamma0 = options.initial_gamma_rad, beta0 = 0.0;
  if (options.data_driven_start) InitialGuess(pts, &gamma0, &beta0);
  if (!(beta0 > 0.0)) beta0 = *std::max_element(pts.rho_s.begin(), pts.rho_s.end());
  if (options.initial_beta > 0.0) beta0 = options.initial_beta;
  double params[2] = {std::clamp(gamma0, 2.0 * kMinGammaRad, 0.9 * kMaxGammaRad), beta0};

  // Pass 1 with a loose robust scale (a tenth of the peak) finds the basin from any start;
  // pass 2 rescales the Cauchy loss to the residuals' own spread (2.5 σ by the MAD), so
  // outliers stop pulling while inliers keep a near-quadratic loss.
  SolveOnce(pts, 0.1 * beta0, params);
  std::vector<double> residuals(pts.phi_rad.size());
  for (size_t i = 0; i < residuals.size(); ++i) {
    residuals[i] = pts.rho_s[i] - params[1] * render::TsDistribution(pts.phi_rad[i], params[0]);
  }
  const double scale = std::max(2.5 * 1.4826 * MedianAbs(residuals), 1e-9 * params[1]);
  const ceres::Solver::Summary summary = SolveOnce(pts, scale, params);
  const double gamma = params[0], beta = params[1];
  if (!std::isfinite(gamma) || !std::isfinite(beta) || !summary.IsSolutionUsable()) {
    return Decline(result, "Levenberg–Marquardt gave no usable solution: " +
                               summary.message);
  }

  // Weighted residual statistics and the Gauss–Newton covariance of (γ, β), each occupied
  // bin counted as one observation (the weights sum to bins_used).
  Eigen::Matrix2d jtj = Eigen::Matrix2d::Zero();
  double wrr = 0.0, wsum = 0.0;
  for (size_t i = 0; i < pts.phi_rad.size(); ++i) {
    const double phi = pts.phi_rad[i], w = pts.weight[i];
    const double d = render::TsDistribution(phi, gamma);
    const double r = pts.rho_s[i] - beta * d;
    // ∂(βD)/∂γ = βD · 2 ln2 φ²/γ³, ∂(βD)/∂β = D (eq. 11).
    const Eigen::Vector2d j(beta * d * 2.0 * render::kLn2 * phi * phi / (gamma * gamma * gamma), d);
    jtj += w * j * j.transpose();
    wrr += w * r * r;
    wsum += w;
  }
  result.rms_residual = wsum > 0.0 ? std::sqrt(wrr / wsum) : 0.0;
  const double dof = std::max(1.0, wsum - 2.0);
  const double det = jtj.determinant();
  const double gamma_se = det > 0.0 ? std::sqrt(wrr / dof * jtj(1, 1) / det) : INFINITY;
  const double beta_se = det > 0.0 ? std::sqrt(wrr / dof * jtj(0, 0) / det) : INFINITY;
  if (gamma <= kMinGammaRad * (1.0 + kBoundMargin) || gamma >= kMaxGammaRad * (1.0 - kBoundMargin)) {
    return Decline(result, fmt::format("γ ran to its bound ({:.4f} rad): the data do not "
                                       "determine the lobe width", gamma));
  }
  if (!(gamma_se <= kMaxGammaRelativeError * gamma)) {
    return Decline(result, fmt::format("γ undetermined: {:.4f} ± {:.4f} rad (no samples near "
                                       "the mirror direction? smallest φ {:.4f} rad)",
                                       gamma, gamma_se, *phi_lo));
  }
  result.lobe.present = true;
  result.lobe.gamma_rad = gamma;
  result.lobe.beta = beta;
  result.lobe.reason = fmt::format(
      "Levenberg–Marquardt (Ceres, Cauchy loss) on {} samples in {} φ bins over {:.4f}–{:.4f} "
      "rad: γ = {:.5f} ± {:.5f} rad, β = {:.4g} ± {:.2g}, n = {} fixed, rms residual {:.3g}",
      pts.phi_rad.size(), pts.bins_used, *phi_lo, *phi_hi, gamma, gamma_se, beta, beta_se,
      input.refractive_index, result.rms_residual);
  return result;
}

}  // namespace impasto::estimator
