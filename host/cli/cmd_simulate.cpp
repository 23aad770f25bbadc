// `impasto simulate` — the virtual painting and rig (issue item 1) and the calibration
// captures (calibration issue item 6).  Thin: builds a SceneConfig from the scene preset,
// an optional scene file and the flags (in that order of precedence, flags last), then
// calls the sim library.
#include <CLI/CLI.hpp>
#include <chrono>
#include <ctime>
#include <cstdio>
#include <memory>
#include <string>

#include "cli/command.h"
#include "sim/output.h"
#include "sim/scene.h"
#include "sim/simulate.h"

namespace impasto::cli {
namespace {

struct SimulateFlags {
  std::string out;
  std::string scene = "default";
  std::string size;
  uint64_t seed = 1;
  std::string palette, basis, noise, format, rig, illuminant, camera, clean = "auto";
  int bits = 0;
  bool lamps_at_infinity = false;
  bool overwrite = false;
  double lamp_distance_mm = 0.0, pitch_mm = 0.0, gamma_rad = 0.0, beta = -1.0, n = 0.0;
  double ambient = -1.0, camera_distance_mm = -1.0;
};

Status ParseSize(const std::string& text, int* w, int* h) {
  const auto x = text.find('x');
  try {
    if (x == std::string::npos) throw std::invalid_argument("no x");
    size_t used_w = 0, used_h = 0;
    *w = std::stoi(text.substr(0, x), &used_w);
    *h = std::stoi(text.substr(x + 1), &used_h);
    if (used_w != x || used_h != text.size() - x - 1) throw std::invalid_argument("junk");
  } catch (const std::exception&) {
    return MakeError(ErrorCode::kInvalidArgument, "expected WxH, e.g. 640x480, got '" + text + "'",
                     "--size");
  }
  if (*w < 8 || *h < 8 || *w > 20000 || *h > 20000) {
    return MakeError(ErrorCode::kInvalidArgument, "sizes must be 8..20000 pixels", "--size");
  }
  return OkStatus();
}

Result<sim::SceneConfig> BuildConfig(const SimulateFlags& f, bool seed_given) {
  sim::SceneConfig c;
  const std::string& s = f.scene;
  if (s == "sphere") {
    c.kind = sim::SceneKind::kSphere;
  } else if (s == "white") {
    c.kind = sim::SceneKind::kWhite;
  } else if (s == "linearity") {
    c.kind = sim::SceneKind::kLinearity;
    c.sensor.knee_fraction = 0.9;  // a real sensor's soft shoulder, for the threshold to find
    c.width = c.height = 256;
  } else if (s != "default") {
    IMPASTO_RETURN_IF_ERROR(sim::ApplySceneFile(s, &c));
  }
  if (!f.size.empty()) IMPASTO_RETURN_IF_ERROR(ParseSize(f.size, &c.width, &c.height));
  if (seed_given) c.seed = f.seed;
  if (!f.palette.empty()) c.palette = f.palette;
  if (!f.basis.empty()) c.basis = f.basis;
  if (!f.noise.empty()) {
    IMPASTO_RETURN_IF_ERROR(sim::ApplyNoisePreset(f.noise, &c.sensor));
    c.noise = f.noise;
  }
  if (!f.format.empty()) c.format = f.format;
  if (f.bits) c.sensor.bits = f.bits;
  if (!f.rig.empty()) {
    c.rig = f.rig;
    c.rig_override.clear();
  }
  if (f.lamps_at_infinity) c.lamps_at_infinity = true;
  if (f.lamp_distance_mm > 0.0) c.lamp_distance_mm = f.lamp_distance_mm;
  if (f.pitch_mm > 0.0) c.pixel_pitch_mm = f.pitch_mm;
  if (!f.illuminant.empty()) c.illuminant = f.illuminant;
  if (!f.camera.empty()) c.camera = f.camera;
  if (f.gamma_rad > 0.0) c.gamma_rad = f.gamma_rad;
  if (f.beta >= 0.0) c.beta = f.beta;
  if (f.n > 0.0) c.refractive_index = f.n;
  if (f.ambient >= 0.0) c.ambient_level = f.ambient;
  if (f.camera_distance_mm >= 0.0) c.camera_distance_mm = f.camera_distance_mm;
  if (f.clean == "yes") c.write_clean = true;
  else if (f.clean == "no") c.write_clean = false;
  return c;
}

void Run(const SimulateFlags& f, bool seed_given, CommandContext& ctx) {
  auto config = BuildConfig(f, seed_given);
  if (!config.ok()) return ReportError(ctx, "simulate", config.error());
  const auto t0 = std::chrono::steady_clock::now();
  const std::clock_t cpu0 = std::clock();
  auto sim = sim::Simulate(*config);
  if (!sim.ok()) return ReportError(ctx, "simulate", sim.error());
  const auto t1 = std::chrono::steady_clock::now();
  const double render_cpu_s = static_cast<double>(std::clock() - cpu0) / CLOCKS_PER_SEC;
  sim::OutputOptions oo;
  oo.overwrite = f.overwrite;
  if (Status s = sim::WriteSimulation(*sim, f.out, oo); !s.ok()) {
    return ReportError(ctx, "simulate", s.error());
  }
  const auto t2 = std::chrono::steady_clock::now();
  const auto secs = [](auto a, auto b) { return std::chrono::duration<double>(b - a).count(); };
  std::printf("simulated %s scene %dx%d, %zu frames, seed %llu: render %.2f s (%.2f s CPU), "
              "write %.2f s -> %s\n",
              sim::SceneKindName(config->kind), config->width, config->height,
              sim->stack.frames.size(), static_cast<unsigned long long>(config->seed),
              secs(t0, t1), render_cpu_s, secs(t1, t2), f.out.c_str());
  ctx.exit_code = 0;
}

}  // namespace

void Register_simulate(CLI::App& app, CommandContext& ctx) {
  auto flags = std::make_shared<SimulateFlags>();
  auto* sub = app.add_subcommand(
      "simulate", "Render a virtual painting (or a calibration capture) with its ground truth");
  sub->add_option("--out", flags->out, "Output stack directory")->required();
  sub->add_option("--scene", flags->scene,
                  "default | sphere | white | linearity | scene.json (docs/simulator.md)");
  sub->add_option("--size", flags->size, "Image size WxH in pixels (default 1250x1000)");
  auto* seed = sub->add_option("--seed", flags->seed, "Random seed (same seed, same bytes)");
  sub->add_option("--palette", flags->palette,
                  "Reflectance set: colorchecker | cie2017 | rawtoaces190 | CSV file");
  sub->add_option("--basis", flags->basis, "CSV (wavelength_nm + 3 columns): project paints on it");
  sub->add_option("--noise", flags->noise, "none | low | realistic | high")
      ->check(CLI::IsMember({"none", "low", "realistic", "high"}));
  sub->add_option("--format", flags->format, "Frame files: tiff | png")
      ->check(CLI::IsMember({"tiff", "png"}));
  sub->add_option("--bits", flags->bits, "ADC depth: 12 | 14 | 16")
      ->check(CLI::IsMember({12, 14, 16}));
  sub->add_option("--rig", flags->rig, "Rig name (calibration/rigs) or JSON file");
  sub->add_flag("--lamps-at-infinity", flags->lamps_at_infinity, "Parallel light, no 1/r^2");
  sub->add_option("--lamp-distance", flags->lamp_distance_mm, "Lamp distance in mm (all lamps)");
  sub->add_option("--pitch", flags->pitch_mm, "Pixel pitch on the canvas in mm (default 0.2)");
  sub->add_option("--illuminant", flags->illuminant, "Lamp SPD name or CSV (default A)");
  sub->add_option("--camera", flags->camera, "Camera sensitivities name or CSV");
  sub->add_option("--gamma", flags->gamma_rad, "Varnish roughness gamma in rad (default 0.07)");
  sub->add_option("--beta", flags->beta, "Specular strength beta (default 40, docs/simulator.md)");
  sub->add_option("--n", flags->n, "Varnish refractive index (default 1.45)");
  sub->add_option("--ambient", flags->ambient, "Ambient level relative to the brightest lamp");
  sub->add_option("--camera-distance", flags->camera_distance_mm, "mm; 0 = orthographic");
  sub->add_option("--clean", flags->clean, "Write noise-free truth frames: auto | yes | no")
      ->check(CLI::IsMember({"auto", "yes", "no"}));
  sub->add_flag("--overwrite", flags->overwrite, "Replace an existing output directory");
  sub->callback([flags, seed, &ctx] { Run(*flags, seed->count() > 0, ctx); });
}

}  // namespace impasto::cli
