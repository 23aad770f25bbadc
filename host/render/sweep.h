// Display renders and sequences: one call from archive + request to a linear image in the
// output space, and the moving-light / moving-view sequences of the paper's closing
// experiment (§6), written as numbered frames and, where OpenImageIO can, one animated file.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "archive/archive.h"
#include "common/result.h"
#include "render/colour_out.h"
#include "render/render.h"
#include "render/render_io.h"

namespace impasto::render {

struct DisplayRequest {
  Lighting lighting;
  View view;
  int width_px = 0;  // 0 = the archive's size
  int height_px = 0;
  ColourOptions colour;
  RenderOptions render;
};

// Renders in CIE 1931 XYZ and converts to the output space (colour_out.h): linear values.
// The output matrix is folded into the lamps' operators (fast_render.h RenderFrameInto), so
// the frame is written once; it matches RenderInto + ApplyMatrix to float rounding.
Result<imaging::ImageF> RenderDisplay(const archive::Archive& archive, const Canvas& canvas,
                                      const spectral::Cmfs& cmfs, const DisplayRequest& request);
// The same request rendered straight into the codes of an 8- or 16-bit file by the fused
// path (fast_render.h RenderFrameInto): the linear output matrix 2^EV · M_space · A (exposure
// and adaptation included, colour_out.h) folded into the lamps' operators, then the sRGB
// transfer for sRGB/P3 and the quantisation of render_io.h Quantise in the same pass.  Within
// one code of Quantise of RenderInto + ApplyMatrix on every pixel (render_command_test.cpp).
Status RenderDisplayInto(const archive::Archive& archive, const Canvas& canvas,
                         const spectral::Cmfs& cmfs, const DisplayRequest& request,
                         imaging::ImageU8* frame);
Status RenderDisplayInto(const archive::Archive& archive, const Canvas& canvas,
                         const spectral::Cmfs& cmfs, const DisplayRequest& request,
                         imaging::ImageU16* frame);

enum class SweepKind { kLight, kView };
struct Sweep {
  SweepKind kind = SweepKind::kLight;
  int frames = 0;
};
// "light:N" or "view:N", 2 ≤ N ≤ 3600.
Result<Sweep> ParseSweep(std::string_view spec);

// Frame i of N: the first lamp turned to azimuth az0 + 360°·i/N at its own elevation (point
// lamps keep their distance), or the viewpoint orbiting the canvas normal the same way (an
// orthographic view becomes a pinhole at 60° elevation, the canvas fitted in the frame).
DisplayRequest SweepFrame(const DisplayRequest& base, const Sweep& sweep, int i);

// out.png → out_0000.png, out_0001.png, …
std::filesystem::path FramePath(const std::filesystem::path& out, int i);

// Renders every frame first (so a failure leaves no partial sequence), then writes them, and
// the animation when `animation` is given.  PNG/TIFF frames (and the GIF) come from the
// fused path, EXR frames from RenderDisplay.
Status WriteSweep(const archive::Archive& archive, const spectral::Cmfs& cmfs,
                  const DisplayRequest& base, const Sweep& sweep,
                  const std::filesystem::path& out, const WriteOptions& write,
                  const std::optional<std::filesystem::path>& animation);

}  // namespace impasto::render
