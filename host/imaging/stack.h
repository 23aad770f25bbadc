// A capture stack: the frames of one painting under each lamp, with everything needed to
// interpret them (lamps, white-board and dark frames, camera, illuminant, geometry).
// Produced by the stack readers (manifest, DiLiGenT, RTI .lp) and by the simulator; consumed
// by the estimator.  Plain data; readers validate it.
#pragma once

#include <array>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "imaging/image.h"
#include "spectral/library.h"
#include "spectral/spectrum.h"

namespace impasto::imaging {

// How code values relate to light.  kLinear: value − black_level is proportional to
// irradiance up to white_level.  kSrgb: 8-bit sRGB-encoded captures (RTI JPEGs), linearised
// on load into a 16-bit linear frame, recorded so predictions can be re-encoded.
enum class Encoding { kLinear, kSrgb };

struct Lamp {
  std::string name;                       // e.g. "TOP", "AZ045"
  // Unit vector from the painting toward the lamp, camera frame (x right, y up, z toward
  // the camera; the painting's plane is z = 0).  For a near lamp: direction at the centre.
  Eigen::Vector3d direction{0.0, 0.0, 1.0};
  // Lamp position in mm in the canvas frame (origin at the canvas centre) when the lamp is a
  // point source at finite distance (1/r² and direction vary across the canvas).
  std::optional<Eigen::Vector3d> position_mm;
  // Per-channel scale the frame must be divided by (DiLiGenT's light_intensities); 1,1,1
  // when the white board already normalises the lamp.
  std::array<double, 3> rgb_intensity{1.0, 1.0, 1.0};
};

struct Frame {
  std::string file;  // file name as captured (relative to the stack directory)
  ImageU16 image;    // 3 channels (RGB), or 1 channel
  Lamp lamp;
};

struct Stack {
  std::string source;                 // directory or file it was read from
  std::string format;                 // "impasto-manifest", "diligent", "rti-lp", "sim"
  std::vector<Frame> frames;          // one per lamp position
  std::vector<ImageU16> white;        // white board under each frame's lamp (same order), or empty
  std::optional<ImageU16> dark;       // dark frame (no lamp), or none
  std::optional<ImageU16> mask;       // nonzero = pixel of interest (DiLiGenT mask.png)
  Encoding encoding = Encoding::kLinear;
  std::string file_format;            // "png", "tiff", "jpeg" — the frames' own format
  double black_level = 0.0;           // code value of no light (when no dark frame)
  double white_level = 65535.0;       // code value at sensor saturation (clipping)
  int bit_depth = 16;                 // of the sensor (12/14/16); codes span 0..white_level
  double white_reflectance = 1.0;     // reflectance factor of the white board (e.g. 0.99)

  // Spectral description, when known (simulated or calibrated booths).  Absent for DiLiGenT
  // and RTI folders: the estimator then works in camera RGB with an assumed camera.
  std::optional<spectral::CameraSensitivities> camera;
  std::optional<spectral::Spectrum> illuminant;  // the lamps' SPD E(λ)
  std::string illuminant_name;

  // Geometry.
  double canvas_width_mm = 0.0;   // 0 when unknown
  double canvas_height_mm = 0.0;
  double pixel_pitch_mm = 0.0;    // size of one pixel on the canvas
  double camera_distance_mm = 0.0;  // 0 = orthographic (camera at infinity)

  int width() const { return frames.empty() ? 0 : frames.front().image.width(); }
  int height() const { return frames.empty() ? 0 : frames.front().image.height(); }
};

}  // namespace impasto::imaging
