// Speed of the renderer (issue item 8): the fast path must reach ≥ 100 output megapixels per
// second on the 2-core CI machine (a 3840×2160 frame under one lamp in < 0.1 s); the
// brute-force spectral path is reported beside it.  The archive is 1920×1080, upsampled
// bilinearly to the output, with a varnish lobe, through the CIE 1931 observer.
//   build-*/bin/render_bench --benchmark_counters_tabular=true
#include <random>

#include <benchmark/benchmark.h>

#include "render/render.h"
#include "render/test_scenes.h"
#include "spectral/library.h"

namespace impasto::render {
namespace {

struct BenchScene {
  archive::Archive archive;
  Canvas canvas;
  Material material;
  Lighting lighting;
  ResponseSet response;
};

const BenchScene& Scene() {
  static const BenchScene* scene = [] {
    std::mt19937_64 rng(1);
    auto* s = new BenchScene{testing::RandomArchive(1920, 1080, rng, 0.6), {}, {}, {}, {}};
    s->canvas = *Canvas::FromArchive(s->archive);
    s->material = MaterialFromArchive(s->archive);
    s->material.lobe = {true, 0.07, 164.0, 1.45, "paper's values"};
    Light l;
    l.spd = *spectral::LoadIlluminant("D65");
    l.direction = Eigen::Vector3d(0.5, 0.3, 0.81).normalized();
    s->lighting.lights.push_back(l);
    s->response = CieXyzResponse(*spectral::LoadObserver());
    return s;
  }();
  return *scene;
}

void Run(benchmark::State& state, RenderPath path, bool perspective, int w, int h,
         int threads = 0) {
  const BenchScene& s = Scene();
  View view;
  if (perspective) view = View{false, 30.0, 60.0, 0.0, 40.0};
  const Camera cam = *Camera::Create(view, s.canvas.width_mm(), s.canvas.height_mm(), w, h);
  RenderOptions opt;
  opt.path = path;
  opt.threads = threads;
  for (auto _ : state) {
    auto img = Render(s.canvas, s.material, s.lighting, cam, s.response, opt);
    benchmark::DoNotOptimize(img);
  }
  // Per second of the benchmark's clock: wall time with UseRealTime, else main-thread CPU.
  state.counters["MPix/s"] = benchmark::Counter(static_cast<double>(w) * h * 1e-6,
                                                benchmark::Counter::kIsIterationInvariantRate);
}

void BM_Fast4kOrtho(benchmark::State& st) { Run(st, RenderPath::kFast, false, 3840, 2160); }
void BM_Fast4kPerspective(benchmark::State& st) { Run(st, RenderPath::kFast, true, 3840, 2160); }
void BM_SpectralHdOrtho(benchmark::State& st) { Run(st, RenderPath::kSpectral, false, 1920, 1080); }
// One thread, timed in CPU time: the per-core figure, immune to other processes on a shared
// machine (the 2-core figure is about twice it: rows are independent).
void BM_Fast4kOrthoOneCoreCpu(benchmark::State& st) {
  Run(st, RenderPath::kFast, false, 3840, 2160, 1);
}
void BM_Fast4kPerspectiveOneCoreCpu(benchmark::State& st) {
  Run(st, RenderPath::kFast, true, 3840, 2160, 1);
}
void BM_SpectralHdOrthoOneCoreCpu(benchmark::State& st) {
  Run(st, RenderPath::kSpectral, false, 1920, 1080, 1);
}
BENCHMARK(BM_Fast4kOrtho)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Fast4kOrthoOneCoreCpu)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Fast4kPerspectiveOneCoreCpu)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_SpectralHdOrthoOneCoreCpu)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Fast4kPerspective)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_SpectralHdOrtho)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace impasto::render

BENCHMARK_MAIN();
