// Benchmarks of the specular fit (issue item 9: "the specular fit under 1 s for a whole
// painting") and of the bounded reflectance solve.  Not a CTest entry; run by hand:
//   build/bench/impasto_specular_bench
#include <cmath>
#include <random>

#include <benchmark/benchmark.h>

#include "estimator/basis.h"
#include "estimator/reflectance.h"
#include "estimator/specular.h"
#include "render/reflection.h"
#include "spectral/library.h"

namespace impasto::estimator {
namespace {

// A painting-like normal field (ridges and valleys, tilts to ~35°) under the booth's 9
// lamps; per pixel the brightest lamp's ρ_S from eq. (10) with γ = 0.07, β = 60, 3 % noise.
struct Painting {
  imaging::ImageF normals;
  SpecularFitInput input;
};

Painting MakePainting(int side) {
  Painting p;
  p.normals = imaging::ImageF(side, side, 3);
  p.input.light_directions = {{0, 0, 1}};
  for (int k = 0; k < 8; ++k) {
    const double a = k * M_PI / 4.0, s = std::sin(M_PI / 4.0);
    p.input.light_directions.emplace_back(s * std::cos(a), s * std::sin(a), std::cos(M_PI / 4.0));
  }
  std::mt19937 rng(1);
  std::normal_distribution<double> g(0.0, 1.0);
  const Eigen::Vector3d v(0, 0, 1);
  p.input.candidates.reserve(static_cast<size_t>(side) * side);
  for (int y = 0; y < side; ++y) {
    for (int x = 0; x < side; ++x) {
      const double px = 0.7 * std::sin(x * 0.05) * std::cos(y * 0.031);
      const double py = 0.7 * std::cos(x * 0.023 + 1.0) * std::sin(y * 0.047);
      const Eigen::Vector3d n = Eigen::Vector3d(-px, -py, 1.0).normalized();
      int best = 0;
      double best_s = 0.0;
      for (size_t j = 0; j < p.input.light_directions.size(); ++j) {
        const auto geo = render::ComputeTsGeometry(n, p.input.light_directions[j], v);
        if (!geo.lit_and_visible) continue;
        const double s = render::TsSpecularFactor(geo, 0.07, 60.0, 1.45) / geo.cos_theta_l;
        if (s > best_s) best_s = s, best = static_cast<int>(j);
      }
      const double s = best_s * (1.0 + 0.03 * g(rng)) + 0.005 * g(rng);
      for (int c = 0; c < 3; ++c) p.normals.at(x, y, c) = static_cast<float>(n(c));
      p.input.candidates.push_back({x, y, best, Eigen::Vector3d::Constant(s)});
    }
  }
  p.input.normals = &p.normals;
  return p;
}

// The estimator hands the fit at most 4 M candidates (EstimatorOptions::specular_max_pixels),
// so side 2000 is the "whole painting" case.
void BM_FitSpecularLobe(benchmark::State& state) {
  const Painting p = MakePainting(static_cast<int>(state.range(0)));
  double gamma = 0.0;
  for (auto _ : state) {
    auto fit = FitSpecularLobe(p.input, {});
    gamma = fit.ok() ? fit->lobe.gamma_rad : -1.0;
    benchmark::DoNotOptimize(gamma);
  }
  state.counters["gamma_rad"] = gamma;
  state.counters["candidates"] = static_cast<double>(p.input.candidates.size());
}
BENCHMARK(BM_FitSpecularLobe)->Arg(500)->Arg(2000)->Unit(benchmark::kMillisecond);

// ReflectanceModel::Solve on measurements that force the bounded step (saturated colours).
void BM_BoundedReflectanceSolve(benchmark::State& state) {
  auto cam = spectral::LoadCamera(spectral::kDefaultCamera);
  auto a = spectral::LoadIlluminant("A");
  auto basis = DefaultBasis();
  if (!cam.ok() || !a.ok() || !basis.ok()) {
    state.SkipWithError("calibration data missing");
    return;
  }
  auto model = ReflectanceModel::Create(*cam, *a, *basis);
  std::mt19937 rng(2);
  std::uniform_real_distribution<double> u(0.0, 1.6);
  std::vector<Eigen::Vector3d> rho(1024);
  for (auto& r : rho) r = Eigen::Vector3d(u(rng), u(rng) * 0.1, u(rng) * 0.1);
  size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(model->Solve(rho[i++ & 1023]));
  }
}
BENCHMARK(BM_BoundedReflectanceSolve);

}  // namespace
}  // namespace impasto::estimator

BENCHMARK_MAIN();
