// Speed of the renderer (issue item 8): the fast path must reach ≥ 100 output megapixels per
// second on the 2-core CI machine (a 3840×2160 frame under one lamp in < 0.1 s); the
// brute-force spectral path is reported beside it.  The archive is 1920×1080, upsampled
// bilinearly to the output, with a varnish lobe, through the CIE 1931 observer.
//   build-*/bin/render_bench --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <cmath>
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
         int threads = 0, bool reuse_frame = false, int lamps = 1) {
  const BenchScene& s = Scene();
  View view;
  if (perspective) view = View{false, 30.0, 60.0, 0.0, 40.0};
  const Camera cam = *Camera::Create(view, s.canvas.width_mm(), s.canvas.height_mm(), w, h);
  RenderOptions opt;
  opt.path = path;
  opt.threads = threads;
  Lighting lighting = s.lighting;
  for (int j = 1; j < lamps; ++j) {  // more lamps around the first, as in the booth (~45°)
    Light l = s.lighting.lights[0];
    const double az = 2.0 * M_PI * j / lamps;
    l.direction = Eigen::Vector3d(0.7 * std::cos(az), 0.7 * std::sin(az), 0.7).normalized();
    lighting.lights.push_back(l);
  }
  imaging::ImageF frame;
  for (auto _ : state) {
    if (reuse_frame) {
      // The frame buffer is reused, as a sweep or preview loop does (RenderInto).
      const Status st = RenderInto(s.canvas, s.material, lighting, cam, s.response, opt, &frame);
      if (!st.ok()) state.SkipWithError(st.error().ToString().c_str());
      benchmark::DoNotOptimize(frame.data());
    } else {
      auto img = Render(s.canvas, s.material, lighting, cam, s.response, opt);
      if (!img.ok()) state.SkipWithError(img.error().ToString().c_str());
      benchmark::DoNotOptimize(img);
    }
  }
  // Per second of the benchmark's clock: wall time with UseRealTime, else main-thread CPU.
  state.counters["MPix/s"] = benchmark::Counter(static_cast<double>(w) * h * 1e-6,
                                                benchmark::Counter::kIsIterationInvariantRate);
}

// Headline (the target, ≥ 100 MP/s at 3840×2160, one lamp, orthographic): wall time,
// all cores, the frame buffer reused.
void BM_Fast4kOrthoReused(benchmark::State& st) {
  Run(st, RenderPath::kFast, false, 3840, 2160, 0, true);
}
// The same with a fresh frame per call (Render): adds the 100 MB allocation and zero fill.
void BM_Fast4kOrtho(benchmark::State& st) { Run(st, RenderPath::kFast, false, 3840, 2160); }
void BM_Fast4kOrtho9LampsReused(benchmark::State& st) {
  Run(st, RenderPath::kFast, false, 3840, 2160, 0, true, 9);
}
void BM_Fast4kPerspectiveReused(benchmark::State& st) {
  Run(st, RenderPath::kFast, true, 3840, 2160, 0, true);
}
void BM_SpectralHdOrtho(benchmark::State& st) { Run(st, RenderPath::kSpectral, false, 1920, 1080); }
// One thread, timed in CPU time: the per-core figure, less sensitive to other processes on a
// shared machine (the 2-core figure is about twice it: rows are independent).
void BM_Fast4kOrthoReusedOneCoreCpu(benchmark::State& st) {
  Run(st, RenderPath::kFast, false, 3840, 2160, 1, true);
}
void BM_Fast4kPerspectiveReusedOneCoreCpu(benchmark::State& st) {
  Run(st, RenderPath::kFast, true, 3840, 2160, 1, true);
}
void BM_SpectralHdOrthoOneCoreCpu(benchmark::State& st) {
  Run(st, RenderPath::kSpectral, false, 1920, 1080, 1);
}
BENCHMARK(BM_Fast4kOrthoReused)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Fast4kOrtho)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Fast4kOrtho9LampsReused)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Fast4kPerspectiveReused)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_SpectralHdOrtho)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Fast4kOrthoReusedOneCoreCpu)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Fast4kPerspectiveReusedOneCoreCpu)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_SpectralHdOrthoOneCoreCpu)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace impasto::render

BENCHMARK_MAIN();
