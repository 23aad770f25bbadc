#include "sim/simulate.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include <Eigen/Dense>
#include <tbb/parallel_for.h>

#include "render/reflection.h"
#include "spectral/table.h"

namespace impasto::sim {
namespace {

using spectral::Spectrum;

std::string Extension(const SceneConfig& c) { return c.format == "png" ? ".png" : ".tiff"; }

std::string FrameName(const char* prefix, size_t j, const std::string& lamp) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%s_%02zu_", prefix, j);
  return buf + lamp;
}

// The brightest lamp's white-board signal at the canvas centre (cos θ_W · I, falloff 1 by
// definition of r_c): the exposure reference of every scene.
double BrightestBoardSignal(const SimInputs& in) {
  double best = 0.0;
  for (size_t j = 0; j < in.lamps.lamps.size(); ++j) {
    const LampAt la = LampAtPoint(in.lamps.lamps[j], Eigen::Vector3d::Zero());
    best = std::max(best, in.lamps.intensities[j] * std::max(0.0, la.l.z()));
  }
  return best;
}

// Camera RGB of `paint` under the ambient SPD, normalised so that white's largest channel
// equals ambient_level × the brightest lamp's board signal.
std::array<double, 3> AmbientRgb(const Simulation& sim, const Spectrum& paint) {
  std::array<double, 3> out{0, 0, 0};
  if (sim.config.ambient_level <= 0.0) return out;
  const auto& cam = sim.inputs.camera.rgb;
  const Spectrum& e = sim.inputs.ambient_illuminant;
  double white_max = 0.0;
  for (int i = 0; i < 3; ++i) white_max = std::max(white_max, spectral::Integrate(e, cam[i]));
  const double scale = sim.config.ambient_level * BrightestBoardSignal(sim.inputs) / white_max;
  for (int i = 0; i < 3; ++i) out[i] = scale * spectral::Integrate(e, paint, cam[i]);
  return out;
}

Status RenderPainting(Simulation* sim) {
  const SceneConfig& c = sim->config;
  const Painting& p = *sim->painting;
  const auto& lamps = sim->inputs.lamps;
  const std::array<double, 3> white = WhiteRgb(sim->inputs);
  std::vector<std::array<double, 3>> paint_rgb, ambient_rgb;
  for (const Spectrum& s : sim->inputs.paints) {
    paint_rgb.push_back(PaintRgb(sim->inputs, s));
    ambient_rgb.push_back(AmbientRgb(*sim, s));
  }
  for (int y = 0; y < p.region.height(); ++y) {
    for (int x = 0; x < p.region.width(); ++x) {
      if (p.region.at(x, y) >= paint_rgb.size()) {
        return MakeError(ErrorCode::kInvalidArgument, "region id beyond the palette",
                         "painting pixel (" + std::to_string(x) + "," + std::to_string(y) + ")");
      }
    }
  }
  const int w = c.width;
  const int h = c.height;
  const double k = sim->exposure_e;
  const bool clean = WantsClean(c);
  // Ambient reaches a tilted facet from the hemisphere it faces: a uniform sky gives
  // irradiance ∝ (1 + n_z)/2 (view factor of a tilted plane to a uniform hemisphere).
  auto ambient_term = [&](int x, int y, double* out) {
    const double vf = 0.5 * (1.0 + p.normals.at(x, y, 2));
    const auto& a = ambient_rgb[p.region.at(x, y)];
    for (int i = 0; i < 3; ++i) out[i] = k * vf * a[i];
  };
  for (size_t j = 0; j < lamps.lamps.size(); ++j) {
    const imaging::Lamp& lamp = lamps.lamps[j];
    const double intensity = lamps.intensities[j];
    auto signal = [&](int y, double* e) {
      for (int x = 0; x < w; ++x) {
        const Eigen::Vector3d n(p.normals.at(x, y, 0), p.normals.at(x, y, 1),
                                p.normals.at(x, y, 2));
        Eigen::Vector3d pos = PixelToCanvasMm(x, y, w, h, c.pixel_pitch_mm);
        pos.z() = p.height_mm.at(x, y);
        const LampAt la = LampAtPoint(lamp, pos);
        const Eigen::Vector3d v = ViewAtPoint(c.camera_distance_mm, pos);
        const render::TsGeometry g = render::ComputeTsGeometry(n.normalized(), la.l, v);
        const double diffuse = render::LambertFactor(g);
        // Beyond φ = 6γ, D(φ, γ) < exp(−36 ln 2) ≈ 1.5e-11 (eq. 11): skip the lobe there.
        const double specular =
            g.phi_rad < 6.0 * c.gamma_rad
                ? render::TsSpecularFactor(g, c.gamma_rad, c.beta, c.refractive_index)
                : 0.0;
        const auto& d = paint_rgb[p.region.at(x, y)];
        double amb[3];
        ambient_term(x, y, amb);
        for (int i = 0; i < 3; ++i) {
          e[3 * x + i] =
              k * la.falloff * intensity * (diffuse * d[i] + specular * white[i]) + amb[i];
        }
      }
    };
    imaging::Frame frame;
    frame.lamp = lamp;
    frame.file = sim->frame_names[j] + Extension(c);
    imaging::ImageF clean_frame;
    RenderFrame(*sim, Stream::kFrame, static_cast<uint32_t>(j), signal, &frame.image,
                clean ? &clean_frame : nullptr);
    sim->stack.frames.push_back(std::move(frame));
    if (clean) sim->clean.push_back(std::move(clean_frame));
  }
  RenderWhiteAndDark(sim);
  // The dark frame sees the painting under the ambient light alone.
  auto dark_signal = [&](int y, double* e) {
    for (int x = 0; x < w; ++x) ambient_term(x, y, e + 3 * x);
  };
  imaging::ImageF clean_dark;
  imaging::ImageU16 dark;
  RenderFrame(*sim, Stream::kDark, 0, dark_signal, &dark, clean ? &clean_dark : nullptr);
  sim->stack.dark = std::move(dark);
  if (clean) sim->clean_dark = std::move(clean_dark);
  return OkStatus();
}

}  // namespace

bool WantsClean(const SceneConfig& c) {
  return c.write_clean.value_or(static_cast<double>(c.width) * c.height <= 4.0e6);
}

Result<Eigen::Vector3d> ProjectOntoBasis(const Spectrum& s, const std::array<Spectrum, 3>& basis) {
  Eigen::Matrix<double, spectral::kNumSamples, 3> b;
  Eigen::Matrix<double, spectral::kNumSamples, 1> v;
  for (int l = 0; l < spectral::kNumSamples; ++l) {
    for (int k = 0; k < 3; ++k) b(l, k) = basis[static_cast<size_t>(k)][l];
    v(l) = s[l];
  }
  Eigen::ColPivHouseholderQR<Eigen::Matrix<double, spectral::kNumSamples, 3>> qr(b);
  if (qr.rank() < 3) {
    return MakeError(ErrorCode::kNumerical, "the 3 basis spectra are linearly dependent",
                     "basis");
  }
  return Eigen::Vector3d(qr.solve(v));
}

std::array<double, 3> WhiteRgb(const SimInputs& in) {
  std::array<double, 3> w{};
  double m = 0.0;
  for (int i = 0; i < 3; ++i) {
    w[i] = spectral::Integrate(in.illuminant, in.camera.rgb[i]);
    m = std::max(m, w[i]);
  }
  for (double& v : w) v /= m;
  return w;
}

std::array<double, 3> PaintRgb(const SimInputs& in, const Spectrum& paint) {
  double m = 0.0;
  for (int i = 0; i < 3; ++i) m = std::max(m, spectral::Integrate(in.illuminant, in.camera.rgb[i]));
  std::array<double, 3> out{};
  for (int i = 0; i < 3; ++i) out[i] = spectral::Integrate(in.illuminant, paint, in.camera.rgb[i]) / m;
  return out;
}

LampAt LampAtPoint(const imaging::Lamp& lamp, const Eigen::Vector3d& p) {
  if (!lamp.position_mm) return {lamp.direction, 1.0};
  const Eigen::Vector3d d = *lamp.position_mm - p;
  const double r2 = d.squaredNorm();
  // Inverse-square law relative to the canvas centre, where the lamp's intensity is defined.
  return {d / std::sqrt(r2), lamp.position_mm->squaredNorm() / r2};
}

Eigen::Vector3d ViewAtPoint(double camera_distance_mm, const Eigen::Vector3d& p) {
  if (camera_distance_mm <= 0.0) return {0.0, 0.0, 1.0};
  return (Eigen::Vector3d(0.0, 0.0, camera_distance_mm) - p).normalized();
}

void RenderFrame(const Simulation& sim, Stream stream, uint32_t index,
                 const std::function<void(int, double*)>& signal, imaging::ImageU16* frame,
                 imaging::ImageF* clean) {
  const int w = sim.config.width;
  const int h = sim.config.height;
  const SensorModel sensor(sim.config.sensor);
  *frame = imaging::ImageU16(w, h, 3);
  if (clean) *clean = imaging::ImageF(w, h, 3);
  tbb::parallel_for(0, h, [&](int y) {
    std::vector<double> e(static_cast<size_t>(3) * w);
    signal(y, e.data());
    Rng rng(sim.config.seed, stream, index, static_cast<uint32_t>(y));
    uint16_t* out = frame->row(y);
    for (int i = 0; i < 3 * w; ++i) {
      // A NaN here would be a bug in a signal callback; make it black rather than leak it.
      const double electrons = std::isfinite(e[static_cast<size_t>(i)]) ? e[static_cast<size_t>(i)] : 0.0;
      out[i] = sensor.Capture(electrons, rng);
      if (clean) clean->row(y)[i] = static_cast<float>(sensor.CleanDn(electrons));
    }
  });
}

void FillStackMetadata(Simulation* sim) {
  const SceneConfig& c = sim->config;
  const SensorModel sensor(c.sensor);
  imaging::Stack& s = sim->stack;
  s.format = "sim";
  s.file_format = c.format;
  s.encoding = imaging::Encoding::kLinear;
  s.black_level = sensor.black_dn();
  s.white_level = sensor.white_dn();
  s.bit_depth = c.sensor.bits;
  s.white_reflectance = c.white_reflectance;
  s.camera = sim->inputs.camera;
  s.illuminant = sim->inputs.illuminant;
  s.illuminant_name = sim->inputs.illuminant_name;
  s.canvas_width_mm = c.width * c.pixel_pitch_mm;
  s.canvas_height_mm = c.height * c.pixel_pitch_mm;
  s.pixel_pitch_mm = c.pixel_pitch_mm;
  s.camera_distance_mm = c.camera_distance_mm;
  sim->gain_e_per_dn = sensor.gain_e_per_dn();
  sim->frame_names.clear();
  for (size_t j = 0; j < sim->inputs.lamps.lamps.size(); ++j) {
    sim->frame_names.push_back(FrameName("frame", j, sim->inputs.lamps.lamps[j].name));
  }
}

void RenderWhiteAndDark(Simulation* sim) {
  const SceneConfig& c = sim->config;
  const auto& lamps = sim->inputs.lamps;
  const std::array<double, 3> white = WhiteRgb(sim->inputs);
  const std::array<double, 3> ambient = AmbientRgb(*sim, Spectrum::Constant(c.white_reflectance));
  const bool clean = WantsClean(c);
  const double k = sim->exposure_e;
  for (size_t j = 0; j < lamps.lamps.size(); ++j) {
    // The board: a flat Lambertian plate of reflectance white_reflectance at z = 0, under
    // the same lamp (same 1/r² and cos θ_W as the painting, METHOD.md eq. 3).
    auto signal = [&](int y, double* e) {
      for (int x = 0; x < c.width; ++x) {
        const LampAt la = LampAtPoint(lamps.lamps[j], PixelToCanvasMm(x, y, c.width, c.height,
                                                                       c.pixel_pitch_mm));
        const double cos_w = std::max(0.0, la.l.z());
        for (int i = 0; i < 3; ++i) {
          e[3 * x + i] = k * (la.falloff * lamps.intensities[j] * cos_w * c.white_reflectance *
                                  white[i] + ambient[i]);
        }
      }
    };
    imaging::ImageU16 board;
    imaging::ImageF clean_board;
    RenderFrame(*sim, Stream::kWhite, static_cast<uint32_t>(j), signal, &board,
                clean ? &clean_board : nullptr);
    sim->stack.white.push_back(std::move(board));
    if (clean) sim->clean_white.push_back(std::move(clean_board));
  }
}

Result<SimInputs> LoadInputs(const SceneConfig& c) {
  SimInputs in;
  const std::string camera = c.camera.empty() ? std::string(spectral::kDefaultCamera) : c.camera;
  IMPASTO_ASSIGN_OR_RETURN(in.camera, spectral::LoadCamera(camera));
  IMPASTO_ASSIGN_OR_RETURN(in.illuminant, spectral::LoadIlluminant(c.illuminant));
  in.illuminant_name = c.illuminant;
  if (c.ambient_level > 0.0) {
    IMPASTO_ASSIGN_OR_RETURN(in.ambient_illuminant, spectral::LoadIlluminant(c.ambient_illuminant));
  }
  IMPASTO_ASSIGN_OR_RETURN(spectral::SpectralTable palette, spectral::LoadReflectanceSet(c.palette));
  if (palette.size() == 0) {
    return MakeError(ErrorCode::kInvalidArgument, "the palette holds no spectra", c.palette);
  }
  in.palette_name = c.palette;
  for (const RegionInfo& region : DefaultRegions()) {
    auto found = palette.Find(region.paint_name);
    const size_t index = found.ok() ? static_cast<size_t>(*found - palette.spectra().data())
                                    : static_cast<size_t>(region.fallback_index) % palette.size();
    in.paint_names.push_back(palette.names()[index]);
    in.paints.push_back(palette.at(index));
  }
  if (!c.basis.empty()) {
    IMPASTO_ASSIGN_OR_RETURN(spectral::SpectralTable basis, spectral::LoadSpectralTable(c.basis));
    if (basis.size() != 3) {
      return MakeError(ErrorCode::kInvalidArgument,
                       "a basis needs exactly 3 spectra, found " + std::to_string(basis.size()),
                       c.basis);
    }
    in.basis = std::array<Spectrum, 3>{basis.at(0), basis.at(1), basis.at(2)};
    for (Spectrum& paint : in.paints) {
      IMPASTO_ASSIGN_OR_RETURN(Eigen::Vector3d sigma, ProjectOntoBasis(paint, *in.basis));
      // S = Σ σ_k S_k (METHOD.md eq. 5): the truth is exactly representable in 3 numbers.
      paint = sigma[0] * (*in.basis)[0] + sigma[1] * (*in.basis)[1] + sigma[2] * (*in.basis)[2];
      in.coefficients.push_back(sigma);
    }
  }
  IMPASTO_ASSIGN_OR_RETURN(in.lamps, ResolveLamps(c));
  if (in.lamps.lamps.empty()) return MakeError(ErrorCode::kInvalidArgument, "no lamps", "rig");
  return in;
}

Result<Simulation> SimulateWith(const SceneConfig& config, SimInputs inputs,
                                std::optional<Painting> painting) {
  switch (config.kind) {
    case SceneKind::kSphere: return SimulateSphere(config, std::move(inputs));
    case SceneKind::kWhite: return SimulateWhite(config, std::move(inputs));
    case SceneKind::kLinearity: return SimulateLinearity(config, std::move(inputs));
    case SceneKind::kPainting: break;
  }
  Simulation sim;
  sim.config = config;
  sim.inputs = std::move(inputs);
  if (painting) {
    if (painting->normals.width() != config.width || painting->normals.height() != config.height) {
      return MakeError(ErrorCode::kInvalidArgument, "painting size differs from the scene size",
                       "painting");
    }
    sim.painting = std::move(*painting);
  } else {
    sim.painting = GeneratePainting(config.painting, config.width, config.height,
                                    config.pixel_pitch_mm, config.seed);
  }
  FillStackMetadata(&sim);
  const double board = BrightestBoardSignal(sim.inputs);
  if (!(board > 0.0)) {
    return MakeError(ErrorCode::kInvalidArgument, "no lamp lights the canvas", "rig");
  }
  sim.exposure_e = config.sensor.exposure_fraction * config.sensor.full_well_e /
                   (config.white_reflectance * board);
  IMPASTO_RETURN_IF_ERROR(RenderPainting(&sim));
  return sim;
}

Result<Simulation> Simulate(const SceneConfig& config) {
  IMPASTO_ASSIGN_OR_RETURN(SimInputs inputs, LoadInputs(config));
  return SimulateWith(config, std::move(inputs));
}

}  // namespace impasto::sim
