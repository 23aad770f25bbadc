// What the simulator renders: every parameter of the virtual painting, rig, camera and sensor,
// with the defaults of issue item 1, and the JSON scene and rig files that override them
// (schema in docs/simulator.md).  Plain data; nothing here touches pixels.
#pragma once

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "common/result.h"
#include "imaging/stack.h"

namespace impasto::sim {

enum class SceneKind { kPainting, kSphere, kWhite, kLinearity };
const char* SceneKindName(SceneKind kind);

// One lamp of a rig file.  Azimuth is measured in the canvas plane from +x toward +y
// (counter-clockwise seen from the camera); incidence from the canvas normal (+z).
struct LampSpec {
  std::string name;
  double azimuth_deg = 0.0;
  double incidence_deg = 0.0;
  // Distance from the canvas centre; nullopt = at infinity (parallel light, no 1/r²).
  std::optional<double> distance_mm;
  // An explicit position overrides azimuth/incidence/distance.
  std::optional<Eigen::Vector3d> position_mm;
  double intensity = 1.0;  // relative radiant intensity (1 = the rig's nominal lamp)
};

struct Rig {
  std::string name;
  std::vector<LampSpec> lamps;
};

// The sensor: electrons to code values (EMVA 1288 linear model: signal = gain⁻¹·electrons
// + black, with shot noise Poisson in electrons and read noise Gaussian in electrons).
struct SensorConfig {
  int bits = 14;                  // ADC depth: codes 0 .. 2^bits − 1 (stored in 16-bit files)
  double full_well_e = 45000.0;   // electrons at saturation; full-frame DSLR at base ISO
  double read_noise_e = 8.0;      // rms electrons
  bool shot_noise = true;
  double black_level_dn = -1.0;   // < 0: 2^bits / 32 (e.g. 512 at 14 bits)
  // The white board under the brightest lamp, at the canvas centre, is exposed to this
  // fraction of full well: the brightest diffuse paint then sits near 60–70 % of full scale.
  double exposure_fraction = 0.65;
  // Electrons above knee_fraction·full_well are compressed smoothly (a real sensor's
  // non-linearity near saturation); 1 = perfectly linear up to the hard clip.
  double knee_fraction = 1.0;

  double BlackLevelDn() const {
    return black_level_dn >= 0.0 ? black_level_dn : std::ldexp(1.0, bits - 5);
  }
  double WhiteLevelDn() const { return std::ldexp(1.0, bits) - 1.0; }  // 2^bits − 1
  // Electrons per code value.
  double GainEPerDn() const { return full_well_e / (WhiteLevelDn() - BlackLevelDn()); }
};

struct PaintingConfig {
  double stroke_height_mm = 0.8;      // nominal impasto thickness of a stroke
  double stroke_cell_mm = 3.5;        // spacing of the jittered grid strokes are placed on
  double edge_width_mm = 0.12;        // width of a stroke's wall: sets the steepest slopes
  double weave_period_mm = 0.8;       // canvas thread spacing
  double weave_amplitude_mm = 0.03;   // canvas relief where paint is thin
  double ground_mm = 0.05;            // gesso + thin paint under everything
};

struct SphereConfig {
  double diameter_mm = 40.0;            // a 1.5-inch bearing ball
  // On the canvas plane: the technician's layout, four balls near the corners of the default
  // 250 × 200 mm field, so the rays from the balls to a lamp 1 m away spread about 14° (two
  // balls 90 mm apart give about 5°, too little to triangulate it to 1 %).
  std::vector<Eigen::Vector2d> centres_mm{{-95.0, 70.0}, {95.0, 70.0}, {-95.0, -70.0},
                                          {95.0, -70.0}};
  double mirror_reflectance = 0.6;       // chrome, roughly flat over 400–700 nm
  double background_reflectance = 0.5;   // matte grey card under the spheres
  double lamp_radius_mm = 25.0;          // the lamp's emitting disc (a projector lens)
  double lamp_angular_radius_deg = 0.6;  // for lamps at infinity
  int supersampling = 6;                 // per axis, inside sphere silhouettes
  // Per axis, in the pixels that show the lamp and their neighbours (sphere_scene.cpp).
  int highlight_supersampling = 64;
  // The lens's point-spread function, a Gaussian of this sigma in pixels (sphere_scene.cpp);
  // 0 = none.  0.7 px: a good lens stopped down (diffraction at f/11 plus demosaicing).
  double psf_sigma_px = 0.7;
};

struct LinearityConfig {
  int steps = 16;                   // exposures, geometric from min to max
  double min_fraction = 0.02;       // of full well (for the target's expected value)
  double max_fraction = 1.6;        // beyond saturation, so clipping is in the series
  double target_reflectance = 0.18; // grey at the centre column
  // The target is a grey wedge along x spanning this many stops (calib_scenes.cpp), so each
  // frame samples a range of levels between the exposure steps; 0 = a uniform target.
  double wedge_stops = 2.0;
};

struct SceneConfig {
  SceneKind kind = SceneKind::kPainting;
  int width = 1250;
  int height = 1000;
  double pixel_pitch_mm = 0.2;   // paper: 1 px ≈ 0.2 mm on a 20×25 cm painting
  uint64_t seed = 1;

  std::string palette = "colorchecker";  // a reflectance set name or CSV path
  std::string basis;                     // "" or CSV (wavelength_nm + 3 columns)
  std::string rig = "booth9";            // calibration/rigs/<name>.json or a path
  bool lamps_at_infinity = false;
  std::optional<double> lamp_distance_mm;  // overrides every lamp's distance
  std::string illuminant = "A";
  std::string camera;                    // "" = spectral::kDefaultCamera
  double camera_distance_mm = 0.0;       // 0 = orthographic, v = (0,0,1)

  double gamma_rad = 0.07;  // METHOD.md eq. (11), the paper's fitted value
  double beta = 40.0;       // specular strength relative to a white diffuser (docs)
  double refractive_index = 1.45;

  double white_reflectance = 0.99;
  double ambient_level = 0.0;        // ambient irradiance relative to the brightest lamp
  std::string ambient_illuminant = "D65";
  SensorConfig sensor;
  std::string noise = "realistic";   // the preset applied (recorded in truth.json)
  std::string format = "tiff";       // frames: tiff or png
  // truth/clean/*.exr; nullopt = only up to 4 MP (a 24 MP stack's clean frames are ~5 GB).
  std::optional<bool> write_clean;

  PaintingConfig painting;
  SphereConfig sphere;
  LinearityConfig linearity;

  std::vector<Rig> rig_override;     // a rig given inline in the scene file (0 or 1)
};

// none: no shot or read noise (still quantised); low: read 2 e−; realistic: read 8 e−;
// high: a high-ISO sensor (full well 6000 e−, read 3 e−).
Status ApplyNoisePreset(std::string_view preset, SensorConfig* sensor);

// Overrides `config` from a JSON scene file; unknown keys and wrong types are errors naming
// the file and the field.
Status ApplySceneFile(const std::filesystem::path& path, SceneConfig* config);
Status ApplySceneJson(std::string_view json_text, std::string_view where, SceneConfig* config);

// A rig by name (calibration/rigs/<name>.json) or path.
Result<Rig> LoadRig(std::string_view name_or_path);
Result<Rig> ParseRigJson(std::string_view json_text, std::string_view where);
std::filesystem::path RigsDir();

// The lamps actually used: rig + scene overrides (distance, at infinity), as stack lamps
// (direction at the canvas centre, position when at finite distance).  The returned
// intensities are in `intensities` (same order).
struct ResolvedLamps {
  std::vector<imaging::Lamp> lamps;
  std::vector<double> intensities;
};
Result<ResolvedLamps> ResolveLamps(const SceneConfig& config);

}  // namespace impasto::sim
