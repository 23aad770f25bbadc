// Speed of the renderer (issue item 8): the fast path must reach ≥ 100 output megapixels per
// second on the 2-core CI machine (a 3840×2160 frame under one lamp in < 0.1 s); the
// brute-force spectral path is reported beside it.  The archive is 1920×1080, upsampled
// bilinearly to the output, with a varnish lobe, through the CIE 1931 observer.
//   build-*/bin/render_bench --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
// "PerPixel" rows force the general per-pixel path (fast_render.h RowKernel::kPerPixel) on
// the same scene, the reference the vector kernel is measured against; "Srgb8" rows write
// the 8-bit sRGB frame in the same pass (matrix, transfer and quantisation fused).
#include <cmath>
#include <random>

#include <benchmark/benchmark.h>

#include "render/colour_out.h"
#include "render/fast_render.h"
#include "render/render.h"
#include "render/render_io.h"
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

enum class Out { kFloat, kFloatPerPixel, kSrgb8Fused, kSrgb8ThreePasses };

void Run(benchmark::State& state, RenderPath path, bool perspective, int w, int h,
         int threads = 0, bool reuse_frame = false, int lamps = 1, Out out = Out::kFloat) {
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
  FrameOutput fo;
  if (out == Out::kFloatPerPixel) fo.kernel = RowKernel::kPerPixel;
  const Eigen::Matrix3d to_srgb = *OutputMatrix(ColourOptions{}, SceneWhite(lighting, s.response));
  if (out == Out::kSrgb8Fused) {
    fo.matrix = to_srgb;
    fo.srgb_transfer = true;
  }
  imaging::ImageF frame;
  imaging::ImageU8 frame8;
  for (auto _ : state) {
    Status st = OkStatus();
    if (out == Out::kSrgb8Fused) {
      st = RenderFrameInto(s.canvas, s.material, lighting, cam, s.response, opt, fo, &frame8);
      benchmark::DoNotOptimize(frame8.data());
    } else if (out == Out::kSrgb8ThreePasses) {
      // What the CLI does today: float frame, then ApplyMatrix, then Quantise (render_io.h).
      st = RenderInto(s.canvas, s.material, lighting, cam, s.response, opt, &frame);
      ApplyMatrix(to_srgb, &frame);
      std::vector<uint16_t> q = Quantise(frame, OutputSpace::kSrgb, 8);
      benchmark::DoNotOptimize(q.data());
    } else if (reuse_frame) {
      // The frame buffer is reused, as a sweep or preview loop does (RenderInto).
      st = RenderFrameInto(s.canvas, s.material, lighting, cam, s.response, opt, fo, &frame);
      benchmark::DoNotOptimize(frame.data());
    } else {
      auto img = Render(s.canvas, s.material, lighting, cam, s.response, opt);
      if (!img.ok()) st = img.error();
      benchmark::DoNotOptimize(img);
    }
    if (!st.ok()) state.SkipWithError(st.error().ToString().c_str());
  }
  // Per second of the benchmark's clock: wall time with UseRealTime, else main-thread CPU.
  state.counters["MPix/s"] = benchmark::Counter(static_cast<double>(w) * h * 1e-6,
                                                benchmark::Counter::kIsIterationInvariantRate);
}

constexpr int kW = 3840, kH = 2160;
constexpr auto kFast = RenderPath::kFast;

// Headline (the target, ≥ 100 MP/s at 3840×2160, one lamp, orthographic): wall time,
// all cores, the frame buffer reused.
void BM_Fast4kOrthoReused(benchmark::State& st) { Run(st, kFast, false, kW, kH, 0, true); }
void BM_Fast4kOrthoReusedPerPixel(benchmark::State& st) {
  Run(st, kFast, false, kW, kH, 0, true, 1, Out::kFloatPerPixel);
}
// The same with a fresh frame per call (Render): adds the 100 MB allocation and zero fill.
void BM_Fast4kOrtho(benchmark::State& st) { Run(st, kFast, false, kW, kH); }
void BM_Fast4kOrthoSrgb8Fused(benchmark::State& st) {
  Run(st, kFast, false, kW, kH, 0, true, 1, Out::kSrgb8Fused);
}
void BM_Fast4kOrthoSrgb8ThreePasses(benchmark::State& st) {
  Run(st, kFast, false, kW, kH, 0, true, 1, Out::kSrgb8ThreePasses);
}
void BM_Fast4kOrtho9LampsReused(benchmark::State& st) {
  Run(st, kFast, false, kW, kH, 0, true, 9);
}
void BM_Fast4kOrtho9LampsReusedPerPixel(benchmark::State& st) {
  Run(st, kFast, false, kW, kH, 0, true, 9, Out::kFloatPerPixel);
}
void BM_Fast4kPerspectiveReused(benchmark::State& st) { Run(st, kFast, true, kW, kH, 0, true); }
void BM_Fast4kPerspective9LampsReused(benchmark::State& st) {
  Run(st, kFast, true, kW, kH, 0, true, 9);
}
void BM_SpectralHdOrtho(benchmark::State& st) { Run(st, RenderPath::kSpectral, false, 1920, 1080); }
// One thread, timed in CPU time: the per-core figure, less sensitive to other processes on a
// shared machine (the 2-core figure is about twice it: rows are independent).
void BM_Fast4kOrthoReusedOneCoreCpu(benchmark::State& st) {
  Run(st, kFast, false, kW, kH, 1, true);
}
void BM_Fast4kOrthoReusedPerPixelOneCoreCpu(benchmark::State& st) {
  Run(st, kFast, false, kW, kH, 1, true, 1, Out::kFloatPerPixel);
}
void BM_Fast4kOrthoSrgb8FusedOneCoreCpu(benchmark::State& st) {
  Run(st, kFast, false, kW, kH, 1, true, 1, Out::kSrgb8Fused);
}
void BM_Fast4kOrtho9LampsReusedOneCoreCpu(benchmark::State& st) {
  Run(st, kFast, false, kW, kH, 1, true, 9);
}
void BM_Fast4kPerspectiveReusedOneCoreCpu(benchmark::State& st) {
  Run(st, kFast, true, kW, kH, 1, true);
}
void BM_SpectralHdOrthoOneCoreCpu(benchmark::State& st) {
  Run(st, RenderPath::kSpectral, false, 1920, 1080, 1);
}
BENCHMARK(BM_Fast4kOrthoReused)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Fast4kOrthoReusedPerPixel)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Fast4kOrtho)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Fast4kOrthoSrgb8Fused)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Fast4kOrthoSrgb8ThreePasses)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Fast4kOrtho9LampsReused)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Fast4kOrtho9LampsReusedPerPixel)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Fast4kPerspectiveReused)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Fast4kPerspective9LampsReused)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_SpectralHdOrtho)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Fast4kOrthoReusedOneCoreCpu)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Fast4kOrthoReusedPerPixelOneCoreCpu)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Fast4kOrthoSrgb8FusedOneCoreCpu)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Fast4kOrtho9LampsReusedOneCoreCpu)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Fast4kPerspectiveReusedOneCoreCpu)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_SpectralHdOrthoOneCoreCpu)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace impasto::render

BENCHMARK_MAIN();
