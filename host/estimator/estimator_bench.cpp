// Speed benchmark (issue item 9; not a test): flat-field + selection + normals + reflectance
// on a synthetic 9-frame 16-bit stack with white board and dark frame, from 1 MP to 24 MP,
// with Google Benchmark, plus the peak memory against the stack's own 16-bit size.
//   impasto_estimator_bench [--benchmark_filter=...] [--dump DIR]   (--dump: a 256×256 stack
//   and its C++ normals as raw files for bench/numpy_reference.py to check itself against)
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <fstream>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>
#include <tbb/parallel_for.h>

#include "estimator/basis.h"
#include "estimator/estimator.h"
#include "estimator/reflectance.h"
#include "spectral/library.h"
#include "estimator/estimator_test_util.h"

namespace {

using impasto::estimator::EstimatorOptions;
using impasto::imaging::ImageU16;
using impasto::imaging::Stack;

// A deterministic hash in [0, 1) (no RNG state shared between threads).
inline double Hash01(uint64_t k) {
  k ^= k >> 33;
  k *= 0xff51afd7ed558ccdULL;
  k ^= k >> 33;
  k *= 0xc4ceb9fe1a85ec53ULL;
  k ^= k >> 33;
  return static_cast<double>(k >> 11) * (1.0 / 9007199254740992.0);
}

// Lambertian bumps (tilts up to ~35°) with four paint colours, uniform noise of ±20 codes, a
// board at ρ_W = 0.99, black level 256 and a dark frame.  Same formulas as numpy_reference.py
// (which keeps its own fixed colours: numpy applies no bounded solve).
Stack Synthesise(int w, int h) {
  Stack s;
  s.source = "synthetic bench stack";
  s.black_level = 256.0;
  s.white_level = 65535.0;
  s.white_reflectance = 0.99;
  const auto lights = impasto::estimator::testing_util::BoothLights(45.0);
  s.frames.resize(lights.size());
  s.white.resize(lights.size());
  for (size_t j = 0; j < lights.size(); ++j) {
    s.frames[j].lamp.direction = lights[j];
    s.frames[j].image = ImageU16(w, h, 3);
    s.white[j] = ImageU16(w, h, 3);
  }
  s.dark = ImageU16(w, h, 3, 256);
  // Four ColorChecker patches as the camera sees them in white-board units (ρ′ = Hσ of their
  // basis projection, eqs 7-8), so the reflectance step meets realistic colours; fallback
  // camera-RGB values when the spectral data cannot be loaded.
  double albedo[4][3] = {{0.6, 0.5, 0.4}, {0.2, 0.3, 0.6}, {0.8, 0.75, 0.7}, {0.1, 0.4, 0.15}};
  auto cc = impasto::spectral::LoadReflectanceSet("colorchecker");
  auto cam = impasto::spectral::LoadCamera(impasto::spectral::kDefaultCamera);
  auto ill = impasto::spectral::LoadIlluminant("A");
  auto basis = impasto::estimator::DefaultBasis();
  if (cc.ok() && cam.ok() && ill.ok() && basis.ok()) {
    auto model = impasto::estimator::ReflectanceModel::Create(*cam, *ill, *basis);
    if (model.ok()) {
      const int patches[4] = {0, 5, 12, 20};
      for (int r = 0; r < 4; ++r) {
        const auto sig = impasto::estimator::ProjectOntoBasis(*basis, cc->at(static_cast<size_t>(patches[r])));
        const Eigen::Vector3d rgb = model->DiffuseRgb(Eigen::Vector3d(sig[0], sig[1], sig[2]));
        for (int k = 0; k < 3; ++k) albedo[r][k] = rgb(k);
      }
    }
  }
  tbb::parallel_for(0, h, [&](int y) {
    for (int x = 0; x < w; ++x) {
      const double u = 0.6 * std::sin(x * 0.05) * std::cos(y * 0.043);
      const double v = 0.6 * std::cos(x * 0.037) * std::sin(y * 0.051);
      const Eigen::Vector3d n = Eigen::Vector3d(u, v, 1.0).normalized();
      const int region = ((x / 97) + (y / 89)) % 4;
      for (size_t j = 0; j < lights.size(); ++j) {
        const double c = std::max(0.0, n.dot(lights[j]));
        for (int k = 0; k < 3; ++k) {
          const uint64_t key = ((static_cast<uint64_t>(y) * w + x) * 16 + j) * 4 + k;
          const double noise = (Hash01(key) - 0.5) * 40.0;
          const double val = 256.0 + 40000.0 * albedo[region][k] * c + noise;
          s.frames[j].image.at(x, y, k) = static_cast<uint16_t>(std::clamp(std::round(val), 0.0, 65535.0));
          const double wv = 256.0 + 40000.0 * 0.99 * lights[j].z() + (Hash01(key ^ 0x5555) - 0.5) * 40.0;
          s.white[j].at(x, y, k) = static_cast<uint16_t>(std::round(wv));
        }
      }
    }
  });
  return s;
}

double StackBytes(const Stack& s) {
  double b = 0.0;
  for (const auto& f : s.frames) b += f.image.sample_count() * 2.0;
  for (const auto& w : s.white) b += w.sample_count() * 2.0;
  if (s.dark) b += s.dark->sample_count() * 2.0;
  return b;
}

double ProcessCpuSeconds() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

double PeakRssBytes() {
  std::ifstream f("/proc/self/status");
  std::string line;
  while (std::getline(f, line)) {
    if (line.rfind("VmHWM:", 0) == 0) return std::stod(line.substr(6)) * 1024.0;
  }
  return 0.0;
}

// One synthetic stack at a time is kept between cases (24 MP: 2.7 GB, ~10 s to render).
const Stack& CachedStack(int w, int h) {
  static std::unique_ptr<Stack> stack;
  if (!stack || stack->frames.front().image.width() != w || stack->frames.front().image.height() != h) {
    stack.reset();
    stack = std::make_unique<Stack>(Synthesise(w, h));
  }
  return *stack;
}

// {width, height, threads, scalar}: scalar = 1 forces every pixel through the scalar path
// (EstimatorOptions::scalar_pass), so the fast path's speed-up is measured in the same run.
void BM_PhotometricPass(benchmark::State& state) {
  const int w = static_cast<int>(state.range(0));
  const int h = static_cast<int>(state.range(1));
  const Stack& stack = CachedStack(w, h);
  EstimatorOptions opt;
  opt.fit_specular = false;
  opt.threads = static_cast<int>(state.range(2));
  opt.scalar_pass = state.range(3) != 0;
  double pass_ms = 0.0;
  double cpu_s = 0.0;
  double bounded_fraction = 0.0;
  double fast_fraction = 0.0;
  double select_fraction = 0.0;
  for (auto _ : state) {
    // Process CPU time around the whole Estimate (pass + model set-up): on a loaded shared
    // machine wall time says little, CPU-seconds per megapixel is what the pass costs.
    const double cpu0 = ProcessCpuSeconds();
    auto r = impasto::estimator::Estimate(stack, opt);
    cpu_s += ProcessCpuSeconds() - cpu0;
    if (!r.ok()) {
      state.SkipWithError(r.error().ToString().c_str());
      return;
    }
    const auto j = nlohmann::json::parse(r->report_json);
    pass_ms = j["timings_ms"]["photometric_pass_ms"].get<double>();
    bounded_fraction = j["counts"]["bounded_reflectance"].get<double>() / (static_cast<double>(w) * h);
    fast_fraction = j["counts"]["fast_path"].get<double>() / (static_cast<double>(w) * h);
    select_fraction = j["counts"]["fast_selection"].get<double>() / (static_cast<double>(w) * h);
    state.SetIterationTime(pass_ms / 1000.0);
    benchmark::DoNotOptimize(r->archive.normal_x.data());
  }
  const double mp = static_cast<double>(w) * h / 1e6;
  state.counters["MP"] = mp;
  state.counters["MP_per_s"] = benchmark::Counter(mp * state.iterations(), benchmark::Counter::kIsRate);
  state.counters["MP_per_cpu_s"] = mp * static_cast<double>(state.iterations()) / cpu_s;
  state.counters["cpu_ms"] = 1e3 * cpu_s / static_cast<double>(state.iterations());
  state.counters["fast_frac"] = fast_fraction;      // all lights kept (fast_pass.cpp)
  state.counters["select_frac"] = select_fraction;  // lights dropped, vectorised (fast_select.cpp)
  state.counters["bounded_frac"] = bounded_fraction;
  state.counters["stack_GB"] = StackBytes(stack) / 1e9;
  state.counters["peak_over_stack"] = PeakRssBytes() / StackBytes(stack);
}
// UseManualTime: the pass as timed inside Estimate (flat-field, selection, normals,
// reflectance), without output allocation and the H model set-up.  Scalar (…/1) beside fast (…/0).
BENCHMARK(BM_PhotometricPass)
    ->ArgsProduct({{1000}, {1000}, {1, 2}, {0, 1}})
    ->UseManualTime()
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_PhotometricPass)
    ->ArgsProduct({{6000}, {4000}, {1, 2}, {0}})
    ->UseManualTime()
    ->Iterations(3)
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_PhotometricPass)
    ->ArgsProduct({{6000}, {4000}, {1, 2}, {1}})
    ->UseManualTime()
    ->Iterations(1)
    ->Unit(benchmark::kMillisecond);

// Task 3 of the speed issue: with the pass fast, do the specular candidate collection (inside
// the pass), the lobe fit and the refinement dominate?  {width, height, threads}; the stage
// timings of one Estimate with fit_specular and refine_normals_with_specular on.
void BM_EstimateWithSpecular(benchmark::State& state) {
  const int w = static_cast<int>(state.range(0));
  const int h = static_cast<int>(state.range(1));
  const Stack& stack = CachedStack(w, h);
  EstimatorOptions opt;
  opt.threads = static_cast<int>(state.range(2));
  opt.refine_normals_with_specular = true;
  for (auto _ : state) {
    const double cpu0 = ProcessCpuSeconds();
    auto r = impasto::estimator::Estimate(stack, opt);
    state.counters["cpu_ms"] = 1e3 * (ProcessCpuSeconds() - cpu0);
    if (!r.ok()) {
      state.SkipWithError(r.error().ToString().c_str());
      return;
    }
    const auto j = nlohmann::json::parse(r->report_json);
    const auto& t = j["timings_ms"];
    state.counters["candidates"] = j["specular"].value("candidates", 0.0);
    state.SetIterationTime(t["total_ms"].get<double>() / 1000.0);
    state.counters["pass_ms"] = t["photometric_pass_ms"].get<double>();
    state.counters["spec_fit_ms"] = t.value("specular_fit_ms", 0.0);
    state.counters["refine_ms"] = t.value("specular_refine_ms", 0.0);
    state.counters["lobe"] = r->archive.specular.present ? 1.0 : 0.0;
  }
}
BENCHMARK(BM_EstimateWithSpecular)->Args({6000, 4000, 2})->UseManualTime()->Iterations(1)->Unit(benchmark::kMillisecond);

int Dump(const char* dir) {
  const int w = 256, h = 256;
  const Stack s = Synthesise(w, h);
  EstimatorOptions opt;
  opt.fit_specular = false;
  auto r = impasto::estimator::Estimate(s, opt);
  if (!r.ok()) {
    std::fprintf(stderr, "%s\n", r.error().ToString().c_str());
    return 1;
  }
  std::fprintf(stderr, "%s\n", r->report_json.c_str());
  std::ofstream f(std::string(dir) + "/cpp_normals.f32", std::ios::binary);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const float v[2] = {r->archive.normal_x.at(x, y), r->archive.normal_y.at(x, y)};
      f.write(reinterpret_cast<const char*>(v), sizeof v);
    }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  for (int i = 1; i + 1 < argc; ++i) {
    if (!std::strcmp(argv[i], "--dump")) return Dump(argv[i + 1]);
  }
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
