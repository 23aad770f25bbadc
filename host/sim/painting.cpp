#include "sim/painting.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include <tbb/parallel_for.h>

#include "sim/rng.h"

namespace impasto::sim {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr int kTileRows = 32;

// How each region is painted.  Stroke sizes are those of a loaded bristle brush on an easel
// painting (a few mm wide, 0.5–2 cm long); heights are multiples of PaintingConfig's
// nominal stroke height.  Angles are in the canvas frame (degrees from +x toward +y).
struct StrokeStyle {
  double probability;  // that a grid cell whose centre falls in the region gets a stroke
  double width_min_mm, width_max_mm;
  double length_min_mm, length_max_mm;
  double height_scale;
  double angle_deg, angle_spread_deg;
  double max_curvature_per_mm;
};

const StrokeStyle& StyleOf(int region) {
  static const StrokeStyle kStyles[] = {
      {0.0, 0, 0, 0, 0, 0.0, 0, 0, 0},                        // sky: flat, weave shows
      {1.0, 3.0, 5.0, 5.0, 9.0, 1.3, 0, 40, 0.06},            // clouds: thick white dabs
      {1.0, 2.5, 4.0, 4.0, 8.0, 1.1, 0, 180, 0.10},           // sun: swirled
      {0.8, 3.0, 5.0, 10.0, 18.0, 0.45, 15, 15, 0.02},        // hills: long, thin paint
      {1.0, 3.0, 5.0, 12.0, 20.0, 0.7, 0, 10, 0.02},          // field: horizontal
      {1.0, 2.5, 4.0, 8.0, 14.0, 0.55, 60, 15, 0.03},         // path: along the path
      {1.0, 2.0, 3.0, 10.0, 16.0, 0.85, 90, 8, 0.01},         // trunk: vertical
      {1.0, 3.0, 5.0, 4.0, 8.0, 1.0, 0, 180, 0.08},           // canopy: dabs
      {1.0, 2.5, 4.0, 8.0, 16.0, 1.4, 90, 12, 0.03},          // figure: heavy impasto
      {1.0, 2.0, 3.0, 3.0, 5.0, 0.8, 0, 180, 0.10},           // head
  };
  return kStyles[std::clamp(region, 0, 9)];
}

struct Stroke {
  double cx_mm, cy_mm;   // centre, canvas frame
  double dx, dy;         // unit direction along the stroke
  double half_length_mm, half_width_mm;
  double curvature_per_mm;
  double height_mm;
  double groove_phase;
  uint16_t region;
  int row_min, row_max, col_min, col_max;  // pixel bounding box (inclusive)
};

double Smoothstep(double x) {
  x = std::clamp(x, 0.0, 1.0);
  return x * x * (3.0 - 2.0 * x);
}

// Paint thickness of one stroke at canvas point (x, y) in mm; 0 outside it.  Cross-section:
// a wall of edge_width at each side (the steep impasto edge), a ridge of paint pushed to the
// sides by the brush, and bristle grooves along the stroke; the load thins toward the end.
double StrokeThickness(const Stroke& s, double x, double y, double edge_width_mm) {
  const double rx = x - s.cx_mm;
  const double ry = y - s.cy_mm;
  const double along = rx * s.dx + ry * s.dy;
  if (std::fabs(along) >= s.half_length_mm) return 0.0;
  const double across = -rx * s.dy + ry * s.dx - s.curvature_per_mm * along * along;
  if (std::fabs(across) >= s.half_width_mm) return 0.0;
  const double to_side_mm = s.half_width_mm - std::fabs(across);
  const double to_end_mm = s.half_length_mm - std::fabs(along);
  const double wall = Smoothstep(to_side_mm / edge_width_mm) *
                      Smoothstep(to_end_mm / (2.0 * edge_width_mm));
  const double ridge = 0.6 * std::exp(-std::pow((to_side_mm - 0.35) / 0.25, 2.0));
  const double groove = 0.15 * std::sin(2.0 * kPi * across / 0.45 + s.groove_phase);
  const double load = 1.0 - 0.35 * (along / s.half_length_mm + 1.0) * 0.5;
  return s.height_mm * wall * load * (1.0 + ridge + groove);
}

// Plain-weave canvas: threads along x and y crossing over and under, with a per-thread
// thickness irregularity (real linen varies by tens of percent).
double Weave(double x_mm, double y_mm, const PaintingConfig& c, uint64_t seed) {
  const double p = c.weave_period_mm;
  const auto thread_x = static_cast<int64_t>(std::floor(x_mm / p));
  const auto thread_y = static_cast<int64_t>(std::floor(y_mm / p));
  const double jitter_x = static_cast<double>(Mix64(seed ^ (thread_x * 2 + 1)) >> 11) * 0x1.0p-53;
  const double jitter_y = static_cast<double>(Mix64(seed ^ (thread_y * 2 + 2)) >> 11) * 0x1.0p-53;
  const double over_under = std::sin(2.0 * kPi * x_mm / p) * std::sin(2.0 * kPi * y_mm / p);
  return c.weave_amplitude_mm * 0.5 * (1.0 + over_under) *
         (0.85 + 0.15 * (jitter_x + jitter_y));
}

std::vector<Stroke> LayOutStrokes(const PaintingConfig& c, int width, int height, double pitch,
                                  uint64_t seed) {
  const double w_mm = width * pitch;
  const double h_mm = height * pitch;
  const double cell = c.stroke_cell_mm;
  const int cells_x = static_cast<int>(std::ceil(w_mm / cell)) + 2;
  const int cells_y = static_cast<int>(std::ceil(h_mm / cell)) + 2;
  const double aspect = w_mm / h_mm;
  std::vector<Stroke> strokes;
  for (int cy = 0; cy < cells_y; ++cy) {
    // One generator per grid row: the layout of a row never depends on another row's draws.
    Rng rng(seed, Stream::kPainting, 0, static_cast<uint32_t>(cy));
    for (int cx = 0; cx < cells_x; ++cx) {
      // Always 8 draws per cell, so every cell's stroke is independent of the regions.
      double r[8];
      for (double& v : r) v = rng.Uniform();
      const double x = (cx - 1 + r[0]) * cell - w_mm / 2;
      const double y = h_mm / 2 - (cy - 1 + r[1]) * cell;
      const double u = (x + w_mm / 2) / w_mm;
      const double t = (h_mm / 2 - y) / h_mm;
      const int region = CompositionRegion(std::clamp(u, 0.0, 1.0), std::clamp(t, 0.0, 1.0),
                                           aspect);
      const StrokeStyle& st = StyleOf(region);
      if (r[2] >= st.probability) continue;
      Stroke s;
      s.cx_mm = x;
      s.cy_mm = y;
      const double angle = (st.angle_deg + st.angle_spread_deg * (2.0 * r[3] - 1.0)) * kPi / 180;
      s.dx = std::cos(angle);
      s.dy = std::sin(angle);
      s.half_length_mm = 0.5 * (st.length_min_mm + r[4] * (st.length_max_mm - st.length_min_mm));
      s.half_width_mm = 0.5 * (st.width_min_mm + r[5] * (st.width_max_mm - st.width_min_mm));
      s.curvature_per_mm = st.max_curvature_per_mm * (2.0 * r[6] - 1.0);
      s.height_mm = c.stroke_height_mm * st.height_scale * (0.75 + 0.5 * r[7]);
      s.groove_phase = 2.0 * kPi * r[0] * 7.0;
      s.region = static_cast<uint16_t>(region);
      const double bend = std::fabs(s.curvature_per_mm) * s.half_length_mm * s.half_length_mm;
      const double reach = std::hypot(s.half_length_mm, s.half_width_mm + bend);
      s.col_min = std::max(0, static_cast<int>(std::floor((x - reach + w_mm / 2) / pitch)));
      s.col_max = std::min(width - 1, static_cast<int>(std::ceil((x + reach + w_mm / 2) / pitch)));
      s.row_min = std::max(0, static_cast<int>(std::floor((h_mm / 2 - y - reach) / pitch)));
      s.row_max = std::min(height - 1, static_cast<int>(std::ceil((h_mm / 2 - y + reach) / pitch)));
      if (s.col_min > s.col_max || s.row_min > s.row_max) continue;
      strokes.push_back(s);
    }
  }
  return strokes;
}

}  // namespace

const std::vector<RegionInfo>& DefaultRegions() {
  static const std::vector<RegionInfo> kRegions = {
      {"sky", "blue sky", 2, false},        {"clouds", "white 9.5 (.05 D)", 18, true},
      {"sun", "yellow", 15, true},          {"hills", "bluish green", 5, true},
      {"field", "yellow green", 10, true},  {"path", "orange", 6, true},
      {"trunk", "dark skin", 0, true},      {"canopy", "foliage", 3, true},
      {"figure", "red", 14, true},          {"head", "light skin", 1, true},
  };
  return kRegions;
}

int CompositionRegion(double u, double t, double aspect) {
  const double x = u * aspect;  // in units of the canvas height, so shapes stay round
  auto in_ellipse = [&](double cu, double ct, double rx, double ry) {
    const double dx = (x - cu * aspect) / rx;
    const double dy = (t - ct) / ry;
    return dx * dx + dy * dy < 1.0;
  };
  if (in_ellipse(0.62, 0.52, 0.035, 0.035)) return 9;                         // head
  if (in_ellipse(0.62, 0.67, 0.045, 0.11)) return 8;                          // figure
  if (std::fabs(x - 0.17 * aspect) < 0.02 && t > 0.3 && t < 0.78) return 6;   // trunk
  if (in_ellipse(0.17, 0.28, 0.12, 0.15) || in_ellipse(0.25, 0.34, 0.08, 0.1)) return 7;
  if (in_ellipse(0.80, 0.15, 0.06, 0.06)) return 2;                           // sun
  if (in_ellipse(0.45, 0.12, 0.10, 0.035) || in_ellipse(0.52, 0.09, 0.07, 0.03)) return 1;
  const double horizon = 0.40 + 0.05 * std::sin(2 * kPi * (1.3 * u + 0.2)) +
                         0.02 * std::sin(2 * kPi * (3.7 * u + 0.5));
  if (t < horizon) return 0;  // sky
  const double hills_end = 0.52 + 0.015 * std::sin(2 * kPi * (2.1 * u + 0.1));
  if (t < hills_end) return 3;
  const double s = (t - hills_end) / (1.0 - hills_end);  // 0 at the hills, 1 at the bottom
  if (std::fabs(u - (0.5 - 0.15 * s)) < 0.01 + 0.09 * s) return 5;  // path
  return 4;                                                          // field
}

imaging::ImageF NormalsFromHeight(const imaging::ImageF& h, double pitch) {
  const int w = h.width();
  const int ht = h.height();
  imaging::ImageF n(w, ht, 3);
  tbb::parallel_for(0, ht, [&](int y) {
    const int y0 = std::max(0, y - 1), y1 = std::min(ht - 1, y + 1);
    for (int x = 0; x < w; ++x) {
      const int x0 = std::max(0, x - 1), x1 = std::min(w - 1, x + 1);
      const double dhdx = x1 > x0 ? (h.at(x1, y) - h.at(x0, y)) / ((x1 - x0) * pitch) : 0.0;
      // Rows go down, y goes up: a smaller row index is a larger y.
      const double dhdy = y1 > y0 ? (h.at(x, y0) - h.at(x, y1)) / ((y1 - y0) * pitch) : 0.0;
      const double norm = std::sqrt(dhdx * dhdx + dhdy * dhdy + 1.0);
      n.at(x, y, 0) = static_cast<float>(-dhdx / norm);
      n.at(x, y, 1) = static_cast<float>(-dhdy / norm);
      n.at(x, y, 2) = static_cast<float>(1.0 / norm);
    }
  });
  return n;
}

Painting GeneratePainting(const PaintingConfig& c, int width, int height, double pitch,
                          uint64_t seed) {
  Painting p;
  p.height_mm = imaging::ImageF(width, height, 1);
  p.region = imaging::Image<uint16_t>(width, height, 1);
  const std::vector<Stroke> strokes = LayOutStrokes(c, width, height, pitch, seed);
  p.stroke_count = static_cast<int>(strokes.size());
  const int tiles = (height + kTileRows - 1) / kTileRows;
  std::vector<std::vector<int>> bucket(static_cast<size_t>(tiles));
  for (size_t i = 0; i < strokes.size(); ++i) {
    for (int t = strokes[i].row_min / kTileRows; t <= strokes[i].row_max / kTileRows; ++t) {
      bucket[static_cast<size_t>(t)].push_back(static_cast<int>(i));
    }
  }
  const double w_mm = width * pitch;
  const double h_mm = height * pitch;
  const uint64_t weave_seed = Mix64(seed ^ 0x5EA5E5ull);
  tbb::parallel_for(0, tiles, [&](int tile) {
    const int r0 = tile * kTileRows;
    const int r1 = std::min(height, r0 + kTileRows);
    std::vector<float> thick(static_cast<size_t>(r1 - r0) * width, 0.0f);
    std::vector<int> owner(thick.size(), -1);
    for (int id : bucket[static_cast<size_t>(tile)]) {
      const Stroke& s = strokes[static_cast<size_t>(id)];
      for (int y = std::max(r0, s.row_min); y <= std::min(r1 - 1, s.row_max); ++y) {
        const double ymm = h_mm / 2 - (y + 0.5) * pitch;
        for (int x = s.col_min; x <= s.col_max; ++x) {
          const double v = StrokeThickness(s, (x + 0.5) * pitch - w_mm / 2, ymm, c.edge_width_mm);
          const size_t k = static_cast<size_t>(y - r0) * width + x;
          // Thickest wins; ties keep the lower id (bucket order), so the merge is
          // independent of thread scheduling.
          if (v > thick[k]) {
            thick[k] = static_cast<float>(v);
            owner[k] = id;
          }
        }
      }
    }
    for (int y = r0; y < r1; ++y) {
      const double ymm = h_mm / 2 - (y + 0.5) * pitch;
      for (int x = 0; x < width; ++x) {
        const size_t k = static_cast<size_t>(y - r0) * width + x;
        const double xmm = (x + 0.5) * pitch - w_mm / 2;
        // Paint fills the weave: its relief fades under ~0.15 mm of paint.
        const double weave = Weave(xmm, ymm, c, weave_seed) * std::exp(-thick[k] / 0.15);
        p.height_mm.at(x, y) = static_cast<float>(c.ground_mm + weave + thick[k]);
        p.region.at(x, y) =
            owner[k] >= 0 ? strokes[static_cast<size_t>(owner[k])].region
                          : static_cast<uint16_t>(CompositionRegion(
                                (x + 0.5) / width, (y + 0.5) / height, w_mm / h_mm));
      }
    }
  });
  p.normals = NormalsFromHeight(p.height_mm, pitch);
  return p;
}

}  // namespace impasto::sim
