#include "sim/output.h"

#include <atomic>
#include <cmath>
#include <string>
#include <system_error>
#include <unistd.h>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "common/atomic_file.h"
#include "imaging/image_io.h"
#include "imaging/stack_io.h"
#include "spectral/grid.h"

namespace impasto::sim {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

json Vec(const Eigen::Vector3d& v) { return json::array({v.x(), v.y(), v.z()}); }

std::string Numbered(size_t i, size_t count, const char* ext) {
  const int digits = std::max(3, static_cast<int>(std::to_string(count).size()));
  return fmt::format("{:0{}d}{}", i + 1, digits, ext);
}

// "name,400,405,...,700" then one row per spectrum: the reflectance-set layout that
// spectral::LoadSpectralTable reads back.
std::string SpectraRowsCsv(const std::vector<std::string>& names,
                           const std::vector<spectral::Spectrum>& spectra) {
  std::string text = "# region spectra of the simulated painting, canonical grid\nname";
  for (int i = 0; i < spectral::kNumSamples; ++i) {
    text += fmt::format(",{}", spectral::kCanonicalGrid.WavelengthNm(i));
  }
  text += "\n";
  for (size_t r = 0; r < spectra.size(); ++r) {
    text += names[r];
    for (int i = 0; i < spectral::kNumSamples; ++i) text += fmt::format(",{}", spectra[r][i]);
    text += "\n";
  }
  return text;
}

json SensorJson(const Simulation& sim) {
  const SensorModel s(sim.config.sensor);
  return {{"bits", sim.config.sensor.bits},
          {"full_well_e", sim.config.sensor.full_well_e},
          {"read_noise_e", sim.config.sensor.read_noise_e},
          {"shot_noise", sim.config.sensor.shot_noise},
          {"black_level_dn", s.black_dn()},
          {"white_level_dn", s.white_dn()},
          {"gain_e_per_dn", s.gain_e_per_dn()},
          {"exposure_fraction", sim.config.sensor.exposure_fraction},
          {"knee_fraction", sim.config.sensor.knee_fraction},
          {"noise_preset", sim.config.noise}};
}

}  // namespace

Status WriteTruth(const Simulation& sim, const fs::path& dir) {
  std::error_code ec;
  fs::create_directories(dir / "clean" / "frames", ec);
  if (!sim.clean_white.empty()) fs::create_directories(dir / "clean" / "white", ec);
  if (ec) return MakeError(ErrorCode::kIo, "cannot create directory: " + ec.message(), dir.string());
  const SceneConfig& c = sim.config;
  json t;
  t["format"] = "impasto-sim-truth";
  t["format_version"] = 1;
  t["scene"] = SceneKindName(c.kind);
  t["seed"] = c.seed;
  t["width"] = c.width;
  t["height"] = c.height;
  t["pixel_pitch_mm"] = c.pixel_pitch_mm;
  t["canvas_width_mm"] = c.width * c.pixel_pitch_mm;
  t["canvas_height_mm"] = c.height * c.pixel_pitch_mm;
  t["camera_distance_mm"] = c.camera_distance_mm;
  t["gamma_rad"] = c.gamma_rad;
  t["beta"] = c.beta;
  t["refractive_index"] = c.refractive_index;
  t["beta_units"] = "specular factor beta*D*F*G/cos(theta_v) multiplies E(lambda) where the "
                    "diffuse term multiplies cos(theta_l)*S(lambda)*E(lambda): beta is relative "
                    "to a perfect white diffuser lit at normal incidence";
  t["illuminant"] = sim.inputs.illuminant_name;
  t["camera"] = sim.inputs.camera.name;
  t["palette"] = sim.inputs.palette_name;
  t["white_reflectance"] = c.white_reflectance;
  t["ambient_level"] = c.ambient_level;
  t["ambient_illuminant"] = c.ambient_level > 0.0 ? c.ambient_illuminant : "";
  t["exposure_e"] = sim.exposure_e;
  t["sensor"] = SensorJson(sim);
  json lamps = json::array();
  for (size_t j = 0; j < sim.inputs.lamps.lamps.size(); ++j) {
    const imaging::Lamp& l = sim.inputs.lamps.lamps[j];
    lamps.push_back({{"name", l.name},
                     {"direction", Vec(l.direction)},
                     {"position_mm", l.position_mm ? Vec(*l.position_mm) : json(nullptr)},
                     {"intensity", sim.inputs.lamps.intensities[j]}});
  }
  t["lamps"] = lamps;
  json files;
  if (sim.painting) {
    const Painting& p = *sim.painting;
    IMPASTO_RETURN_IF_ERROR(imaging::WriteImage(p.normals, dir / "normals.exr"));
    IMPASTO_RETURN_IF_ERROR(imaging::WriteImage(p.height_mm, dir / "height_mm.exr"));
    IMPASTO_RETURN_IF_ERROR(imaging::WriteImage(p.region, dir / "regions.png"));
    std::vector<std::string> names;
    json regions = json::array();
    for (size_t r = 0; r < DefaultRegions().size(); ++r) {
      names.push_back(DefaultRegions()[r].name);
      json region = {{"id", r}, {"name", DefaultRegions()[r].name},
                     {"paint", sim.inputs.paint_names[r]}};
      if (!sim.inputs.coefficients.empty()) {
        const Eigen::Vector3d& s = sim.inputs.coefficients[r];
        region["coefficients"] = {s[0], s[1], s[2]};
      }
      regions.push_back(region);
    }
    t["regions"] = regions;
    IMPASTO_RETURN_IF_ERROR(
        WriteFileAtomically(dir / "palette.csv", SpectraRowsCsv(names, sim.inputs.paints)));
    files["normals"] = "normals.exr";
    files["height_mm"] = "height_mm.exr";
    files["regions"] = "regions.png";
    files["palette"] = "palette.csv";
    if (sim.inputs.basis) {
      imaging::ImageF coeff(c.width, c.height, 3);
      for (int y = 0; y < c.height; ++y) {
        for (int x = 0; x < c.width; ++x) {
          const Eigen::Vector3d& s = sim.inputs.coefficients[p.region.at(x, y)];
          for (int k = 0; k < 3; ++k) coeff.at(x, y, k) = static_cast<float>(s[k]);
        }
      }
      IMPASTO_RETURN_IF_ERROR(imaging::WriteImage(coeff, dir / "coefficients.exr"));
      const auto& b = *sim.inputs.basis;
      IMPASTO_RETURN_IF_ERROR(WriteFileAtomically(
          dir / "basis.csv", SpectraRowsCsv({"S0", "S1", "S2"}, {b[0], b[1], b[2]})));
      files["coefficients"] = "coefficients.exr";
      files["basis"] = "basis.csv";
    }
  }
  json clean = json::array(), clean_white = json::array();
  for (size_t i = 0; i < sim.clean.size(); ++i) {
    const std::string name = "clean/frames/" + Numbered(i, sim.clean.size(), ".exr");
    IMPASTO_RETURN_IF_ERROR(imaging::WriteImage(sim.clean[i], dir / name));
    clean.push_back(name);
  }
  for (size_t i = 0; i < sim.clean_white.size(); ++i) {
    const std::string name = "clean/white/" + Numbered(i, sim.clean_white.size(), ".exr");
    IMPASTO_RETURN_IF_ERROR(imaging::WriteImage(sim.clean_white[i], dir / name));
    clean_white.push_back(name);
  }
  files["clean_frames"] = clean;
  files["clean_white"] = clean_white;
  if (sim.clean_dark) {
    IMPASTO_RETURN_IF_ERROR(imaging::WriteImage(*sim.clean_dark, dir / "clean/dark.exr"));
    files["clean_dark"] = "clean/dark.exr";
  }
  t["clean_units"] = "code values (DN) incl. black level, linear, before noise, knee, clipping "
                     "and quantisation";
  t["files"] = files;
  try {
    t["scene_truth"] = json::parse(sim.scene_truth_json);
  } catch (const json::exception& e) {
    return MakeError(ErrorCode::kInternal, std::string("scene truth: ") + e.what(), "truth.json");
  }
  return WriteFileAtomically(dir / "truth.json", t.dump(2) + "\n");
}

Status WriteSimulation(const Simulation& sim, const fs::path& out_dir, const OutputOptions& options) {
  std::error_code ec;
  const fs::path target = fs::absolute(out_dir, ec);
  if (ec) return MakeError(ErrorCode::kIo, ec.message(), out_dir.string());
  if (fs::exists(target) && !options.overwrite) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "output directory exists (pass --overwrite to replace it)", target.string());
  }
  fs::create_directories(target.parent_path(), ec);
  static std::atomic<int> counter{0};
  const std::string stem = target.filename().string();
  const fs::path temp = target.parent_path() /
                        fmt::format(".{}.tmp-{}-{}", stem, ::getpid(), counter.fetch_add(1));
  fs::remove_all(temp, ec);
  auto fail = [&](const Error& e) -> Status {
    std::error_code ignore;
    fs::remove_all(temp, ignore);
    return e;
  };
  imaging::StackWriteOptions wo;
  wo.frame_format = sim.config.format;
  if (Status s = imaging::WriteStack(sim.stack, temp, wo); !s.ok()) return fail(s.error());
  if (Status s = WriteTruth(sim, temp / "truth"); !s.ok()) return fail(s.error());
  fs::path old;
  if (fs::exists(target)) {
    old = target.parent_path() / fmt::format(".{}.old-{}", stem, ::getpid());
    fs::remove_all(old, ec);
    fs::rename(target, old, ec);
    if (ec) return fail(MakeError(ErrorCode::kIo, "cannot move the old output aside: " + ec.message(),
                                  target.string()));
  }
  fs::rename(temp, target, ec);
  if (ec) {
    if (!old.empty()) fs::rename(old, target, ec);
    return fail(MakeError(ErrorCode::kIo, "cannot rename the finished output into place",
                          target.string()));
  }
  if (!old.empty()) fs::remove_all(old, ec);
  return OkStatus();
}

}  // namespace impasto::sim
