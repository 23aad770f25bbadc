// The virtual painting: a picture of a few painted regions (sky, sun, clouds, hills, a
// field, a path, a tree, a figure) laid down as impasto brush strokes over canvas weave.
// The composition is defined on the canvas in relative coordinates, so it is the same
// picture at any size; the relief (stroke thickness, walls, bristle grooves, weave) is
// defined in millimetres, so slopes are physical at the chosen pixel pitch.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "imaging/image.h"
#include "sim/scene.h"

namespace impasto::sim {

struct RegionInfo {
  std::string name;        // "sky", "figure", ...
  std::string paint_name;  // preferred palette entry (ColorChecker names)
  int fallback_index = 0;  // palette index when the palette has no such name (mod size)
  bool has_strokes = true; // false: a flat area (thin paint over the weave)
};

// The regions of the default composition, in region-id order.
const std::vector<RegionInfo>& DefaultRegions();

struct Painting {
  imaging::ImageF height_mm;         // 1 channel, surface height above the canvas plane
  imaging::Image<uint16_t> region;   // 1 channel, index into DefaultRegions()
  imaging::ImageF normals;           // 3 channels, unit (x right, y up, z toward camera)
  int stroke_count = 0;
};

// Deterministic for (config, seed): strokes come from one RNG stream in a fixed order and
// are merged by an order-independent rule (thickest wins), so threading changes nothing.
Painting GeneratePainting(const PaintingConfig& config, int width, int height,
                          double pixel_pitch_mm, uint64_t seed);

// Unit normals of a height field by central differences at the pixel pitch (one-sided at
// the border): n ∝ (−∂h/∂x, −∂h/∂y, 1) with y up (image rows go down).
imaging::ImageF NormalsFromHeight(const imaging::ImageF& height_mm, double pixel_pitch_mm);

// Region of the composition at relative canvas coordinates u (0 left .. 1 right) and
// t (0 top .. 1 bottom), aspect = width / height of the canvas.
int CompositionRegion(double u, double t, double aspect);

}  // namespace impasto::sim
