// Calibration captures (calibration issue item 6): mirror spheres under each lamp, the white
// board alone, and an exposure series of a grey target.  Each writes what a calibration tool
// should recover into scene_truth_json.
#include <algorithm>
#include <cmath>
#include <vector>

#include <nlohmann/json.hpp>
#include <tbb/parallel_for.h>

#include "sim/calib_scenes.h"
#include "sim/simulate.h"

namespace impasto::sim {
namespace {

using nlohmann::json;

Simulation Begin(const SceneConfig& config, SimInputs inputs) {
  Simulation sim;
  sim.config = config;
  sim.inputs = std::move(inputs);
  FillStackMetadata(&sim);
  return sim;
}

// Exposure as in the painting scene: the white board under the brightest lamp at the
// canvas centre reaches exposure_fraction of full well.
Status SetExposure(Simulation* sim) {
  double best = 0.0;
  for (size_t j = 0; j < sim->inputs.lamps.lamps.size(); ++j) {
    const LampAt la = LampAtPoint(sim->inputs.lamps.lamps[j], Eigen::Vector3d::Zero());
    best = std::max(best, sim->inputs.lamps.intensities[j] * std::max(0.0, la.l.z()));
  }
  if (!(best > 0.0)) return MakeError(ErrorCode::kInvalidArgument, "no lamp lights the canvas", "rig");
  sim->exposure_e = sim->config.sensor.exposure_fraction * sim->config.sensor.full_well_e /
                    (sim->config.white_reflectance * best);
  return OkStatus();
}

// The target is a continuous grey wedge along x, like a photographic step wedge without
// steps: reflectance target·2^(stops·(u − ½)) with u ∈ (0, 1) across the image, so the centre
// column has the nominal reflectance.  Each frame then spans `stops` of levels, which fills
// the gaps between exposure steps (a uniform target samples the response only at the steps,
// and the knee falls between them).
double WedgeFactor(int x, int width, double stops) {
  const double u = (x + 0.5) / width;
  return std::exp2(stops * (u - 0.5));
}

}  // namespace

Result<Simulation> SimulateWhite(const SceneConfig& config, SimInputs inputs) {
  Simulation sim = Begin(config, std::move(inputs));
  IMPASTO_RETURN_IF_ERROR(SetExposure(&sim));
  RenderWhiteAndDark(&sim);
  // The board captures are the stack's frames (what a calibration tool reads); the same
  // images also fill the white list so the stack stays self-consistent.
  for (size_t j = 0; j < sim.stack.white.size(); ++j) {
    imaging::Frame f;
    f.lamp = sim.inputs.lamps.lamps[j];
    f.image = sim.stack.white[j];
    f.file = sim.frame_names[j] + (config.format == "png" ? ".png" : ".tiff");
    sim.stack.frames.push_back(std::move(f));
  }
  sim.clean = sim.clean_white;
  imaging::ImageU16 dark;
  imaging::ImageF clean_dark;
  const bool clean = WantsClean(config);
  RenderFrame(sim, Stream::kDark, 0, [&](int, double* e) {
    std::fill(e, e + 3 * config.width, 0.0);
  }, &dark, clean ? &clean_dark : nullptr);
  sim.stack.dark = std::move(dark);
  if (clean) sim.clean_dark = std::move(clean_dark);
  json t;
  t["scene"] = "white";
  t["model"] = "electrons = exposure_e * I_j * (r_c/r)^2 * cos(theta_W) * white_reflectance * "
               "white_rgb[i]; r_c = lamp distance to the canvas centre";
  t["exposure_e"] = sim.exposure_e;
  sim.scene_truth_json = t.dump(2);
  return sim;
}

Result<Simulation> SimulateLinearity(const SceneConfig& config, SimInputs inputs) {
  Simulation sim = Begin(config, std::move(inputs));
  IMPASTO_RETURN_IF_ERROR(SetExposure(&sim));
  const LinearityConfig& lc = config.linearity;
  // The lamp nearest the camera axis lights the target (TOP in booth9).
  size_t top = 0;
  for (size_t j = 0; j < sim.inputs.lamps.lamps.size(); ++j) {
    if (sim.inputs.lamps.lamps[j].direction.z() > sim.inputs.lamps.lamps[top].direction.z()) top = j;
  }
  const imaging::Lamp lamp = sim.inputs.lamps.lamps[top];
  const std::array<double, 3> grey =
      PaintRgb(sim.inputs, spectral::Spectrum::Constant(lc.target_reflectance));
  const double grey_max = std::max({grey[0], grey[1], grey[2]});
  const SensorModel sensor(config.sensor);
  const LampAt centre = LampAtPoint(lamp, Eigen::Vector3d::Zero());
  const double centre_signal = centre.l.z() * grey_max;  // brightest channel, canvas centre
  const bool clean = WantsClean(config);
  sim.frame_names.clear();
  json exposures = json::array();
  for (int s = 0; s < lc.steps; ++s) {
    // Geometric series: equal steps in stops between min and max fraction of full well.
    const double fraction =
        lc.min_fraction * std::pow(lc.max_fraction / lc.min_fraction, s / double(lc.steps - 1));
    const double k = fraction * config.sensor.full_well_e / centre_signal;
    auto signal = [&](int y, double* e) {
      for (int x = 0; x < config.width; ++x) {
        const LampAt la = LampAtPoint(lamp, PixelToCanvasMm(x, y, config.width, config.height,
                                                            config.pixel_pitch_mm));
        const double wedge = WedgeFactor(x, config.width, lc.wedge_stops);
        for (int i = 0; i < 3; ++i) {
          e[3 * x + i] = k * wedge * la.falloff * std::max(0.0, la.l.z()) * grey[i];
        }
      }
    };
    char name[32];
    std::snprintf(name, sizeof name, "exposure_%02d", s);
    sim.frame_names.push_back(name);
    imaging::Frame f;
    f.lamp = lamp;
    f.file = std::string(name) + (config.format == "png" ? ".png" : ".tiff");
    imaging::ImageF clean_frame;
    RenderFrame(sim, Stream::kFrame, static_cast<uint32_t>(s), signal, &f.image,
                clean ? &clean_frame : nullptr);
    sim.stack.frames.push_back(std::move(f));
    if (clean) sim.clean.push_back(std::move(clean_frame));
    exposures.push_back({{"file", std::string(name)},
                         {"relative_exposure", fraction / lc.min_fraction},
                         {"centre_electrons_max_channel", fraction * config.sensor.full_well_e},
                         {"centre_clean_dn_max_channel",
                          sensor.CleanDn(fraction * config.sensor.full_well_e)}});
  }
  json t;
  t["scene"] = "linearity";
  t["lamp"] = lamp.name;
  t["target_reflectance"] = lc.target_reflectance;
  t["wedge"] = {{"stops", lc.wedge_stops},
                {"model", "reflectance = target_reflectance * 2^(stops * ((x + 0.5) / width - 0.5))"}};
  t["exposures"] = exposures;
  t["black_level_dn"] = sensor.black_dn();
  t["saturation_dn"] = sensor.white_dn();
  t["knee_fraction"] = config.sensor.knee_fraction;
  t["knee_dn"] = sensor.CleanDn(config.sensor.knee_fraction * config.sensor.full_well_e);
  // Where the response falls 1 % below linear: the threshold a linearity tool must find.
  t["linearity_limit_1pct_dn"] = sensor.LinearityLimitDn(0.01);
  sim.scene_truth_json = t.dump(2);
  return sim;
}

// The blur matters for the sphere scene's highlight: the lamp's image in a chrome ball is
// about a pixel wide and hundreds of times brighter than saturation, so without a PSF the
// saturated blob is the set of pixels the disc touches and its centroid locks to the pixel
// grid (0.3 px, i.e. 0.7 degrees on a ball 100 px across).  A real lens spreads it into a
// round saturated core a few pixels wide with an unsaturated skirt, as in real RTI captures.
void BlurPsf(int w, int h, double sigma, std::vector<double>* image) {
  if (!(sigma > 0.0)) return;
  const size_t row = 3 * static_cast<size_t>(w);
  std::vector<double>& img = *image;
  const int radius = static_cast<int>(std::ceil(5.0 * sigma));
  std::vector<double> k(static_cast<size_t>(2 * radius + 1));
  double sum = 0.0;
  for (int i = -radius; i <= radius; ++i) {
    sum += k[static_cast<size_t>(i + radius)] = std::exp(-0.5 * i * i / (sigma * sigma));
  }
  for (double& v : k) v /= sum;
  std::vector<double> tmp(img.size());
  tbb::parallel_for(0, h, [&](int y) {  // along x
    const double* in = img.data() + row * static_cast<size_t>(y);
    double* out = tmp.data() + row * static_cast<size_t>(y);
    for (int x = 0; x < w; ++x) {
      for (int ch = 0; ch < 3; ++ch) {
        double acc = 0.0;
        for (int i = -radius; i <= radius; ++i) {
          acc += k[static_cast<size_t>(i + radius)] * in[3 * std::clamp(x + i, 0, w - 1) + ch];
        }
        out[3 * x + ch] = acc;
      }
    }
  });
  tbb::parallel_for(0, h, [&](int y) {  // along y
    double* out = img.data() + row * static_cast<size_t>(y);
    for (size_t q = 0; q < row; ++q) {
      double acc = 0.0;
      for (int i = -radius; i <= radius; ++i) {
        acc += k[static_cast<size_t>(i + radius)] *
               tmp[row * static_cast<size_t>(std::clamp(y + i, 0, h - 1)) + q];
      }
      out[q] = acc;
    }
  });
}

void SplatThroughPsf(int w, int h, double sigma, const std::vector<PointSample>& samples,
                     std::vector<double>* signal) {
  // Φ(z) = ½ erfc(−z/√2), the standard normal distribution function.
  auto phi = [](double z) { return 0.5 * std::erfc(-z / std::sqrt(2.0)); };
  const int radius = sigma > 0.0 ? static_cast<int>(std::ceil(5.0 * sigma)) + 1 : 0;
  std::vector<double> kx(static_cast<size_t>(2 * radius + 1)), ky(kx.size());
  for (const PointSample& s : samples) {
    const int cx = static_cast<int>(std::lround(s.x_px)), cy = static_cast<int>(std::lround(s.y_px));
    if (!(sigma > 0.0)) {  // the pixel box alone: the sample's own pixel
      (*signal)[static_cast<size_t>(std::clamp(cy, 0, h - 1)) * static_cast<size_t>(w) +
                static_cast<size_t>(std::clamp(cx, 0, w - 1))] += s.weight;
      continue;
    }
    // Separable weights: the Gaussian along each axis integrated over the pixel's extent.
    double sx = 0.0, sy = 0.0;
    for (int i = -radius; i <= radius; ++i) {
      const double dx = cx + i - s.x_px, dy = cy + i - s.y_px;
      sx += kx[static_cast<size_t>(i + radius)] = phi((dx + 0.5) / sigma) - phi((dx - 0.5) / sigma);
      sy += ky[static_cast<size_t>(i + radius)] = phi((dy + 0.5) / sigma) - phi((dy - 0.5) / sigma);
    }
    for (int j = -radius; j <= radius; ++j) {
      const size_t yy = static_cast<size_t>(std::clamp(cy + j, 0, h - 1));
      const double wy = s.weight * ky[static_cast<size_t>(j + radius)] / (sx * sy);
      for (int i = -radius; i <= radius; ++i) {
        const size_t xx = static_cast<size_t>(std::clamp(cx + i, 0, w - 1));
        (*signal)[yy * static_cast<size_t>(w) + xx] += wy * kx[static_cast<size_t>(i + radius)];
      }
    }
  }
}

}  // namespace impasto::sim
