// The per-pixel photometric pass (see photometric.h).  Equation numbers are METHOD.md's.
#include "estimator/photometric.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>

#include <tbb/combinable.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include "estimator/fast_pass.h"
#include "estimator/selection.h"

namespace impasto::estimator {

void FillTile(const FlatFieldSetup& s, double cx, double cy, TileConstants& t) {
  s.DirectionsAt(cx, cy, t.directions);
  const Eigen::Vector3d p((cx - 0.5 * s.width) * s.pixel_pitch_mm,
                          (0.5 * s.height - cy) * s.pixel_pitch_mm, 0.0);
  for (int j = 0; j < s.lights; ++j) {
    const auto ju = static_cast<size_t>(j);
    if (!s.whites.empty()) {
      // Eq. (3): the board's output at normal incidence is (W − D)/cos θ_W; it already carries
      // the lamp's 1/r² at this pixel, so I′ = (I − D) · ρ_W · cos θ_W / (W − D).
      const float k = s.white_reflectance * t.directions[ju].z();
      t.k[j][0] = t.k[j][1] = t.k[j][2] = k;
    } else {
      // No board: divide by the lamp's intensity; a near lamp's 1/r² is undone relative to
      // the canvas centre so that I′ stays proportional to α n·l.
      double falloff = 1.0;
      if (s.near_lights) falloff = (s.positions_mm[ju] - p).squaredNorm() / s.positions_mm[ju].squaredNorm();
      for (int c = 0; c < 3; ++c) t.k[j][c] = static_cast<float>(s.inv_intensity[ju][static_cast<size_t>(c)] * falloff);
    }
  }
}

// Eqs (3), (6): dark subtraction and flat-field of every sample of pixel (x, y).
void LoadSamples(const FlatFieldSetup& s, const SelectionParams& p, const TileConstants& t, int x,
                 int y, PixelSamples& ps) {
  const size_t pix = static_cast<size_t>(y) * static_cast<size_t>(s.width) + static_cast<size_t>(x);
  const size_t idx = pix * static_cast<size_t>(s.channels);
  float d[3] = {s.black_level, s.black_level, s.black_level};
  if (s.dark) {
    const uint16_t* dp = s.dark + pix * static_cast<size_t>(s.dark_channels);
    for (int c = 0; c < 3; ++c) d[c] = dp[s.dark_channels == 3 ? c : 0];
  }
  const bool white = !s.whites.empty();
  const int g_channel = s.channels == 3 ? 1 : 0;
  for (int j = 0; j < s.lights; ++j) {
    const uint16_t* fp = s.frames[static_cast<size_t>(j)] + idx;
    const uint16_t* wp = white ? s.whites[static_cast<size_t>(j)] + idx : nullptr;
    bool sat = false;
    bool bad = false;
    float num[3];
    float* f = ps.f[j];
    for (int c = 0; c < s.channels; ++c) {
      const float raw = fp[c];
      sat |= raw >= s.saturation_code;
      num[c] = raw - d[c];
      if (white) {
        const float w = wp[c];
        const float den = w - d[c];
        // A clipped or unlit board pixel cannot normalise this sample (eq. 6 would be wrong
        // or divide by ~0): the sample is unusable, never a NaN.
        if (w >= s.saturation_code || den <= s.noise_floor_codes || den <= 0.0f) {
          bad = true;
          f[c] = 0.0f;
        } else {
          f[c] = num[c] * t.k[j][c] / den;
        }
      } else {
        f[c] = num[c] * t.k[j][c];
      }
    }
    if (s.channels == 1) {
      f[1] = f[2] = f[0];
      num[1] = num[2] = num[0];
    }
    const float mean_f = (f[0] + f[1] + f[2]) * (1.0f / 3.0f);
    ps.mean[j] = mean_f;
    ps.g[j] = p.use_luminance ? mean_f : f[g_channel == 1 ? 1 : 0];
    const float signal = p.use_luminance ? (num[0] + num[1] + num[2]) * (1.0f / 3.0f) : num[g_channel == 1 ? 1 : 0];
    ps.saturated[j] = sat;
    ps.unusable[j] = bad;
    ps.below_floor[j] = !bad && signal < s.noise_floor_codes;
  }
}

namespace {

// Pixel i of a fast-path block with every sample usable, as LoadSamples would give it.
void CopySamples(const FastBlock& b, int i, int lights, PixelSamples& ps) {
  for (int j = 0; j < lights; ++j) {
    for (int c = 0; c < 3; ++c) ps.f[j][c] = b.f[j][c][i];
    ps.mean[j] = b.mean[j][i];
    ps.g[j] = b.g[j][i];
    ps.saturated[j] = ps.unusable[j] = ps.below_floor[j] = false;
  }
}

}  // namespace

bool InMask(const FlatFieldSetup& s, int x, int y) {
  if (!s.mask) return true;
  const size_t pix = static_cast<size_t>(y) * static_cast<size_t>(s.width) + static_cast<size_t>(x);
  return s.mask[pix * static_cast<size_t>(s.mask_channels)] != 0;
}

SelectionParams ResolveSelection(const EstimatorOptions& o) {
  SelectionParams p;
  p.selection = o.selection;
  p.w1 = static_cast<float>(o.w1);
  p.w2 = static_cast<float>(o.w2);
  p.use_luminance = o.use_luminance;
  p.min_kept = std::max(3, o.min_kept);
  p.max_sqrt_cond = static_cast<float>(o.max_sqrt_cond);
  p.max_rejections = std::max(0, o.max_rejections);
  p.outlier_fraction = static_cast<float>(o.outlier_fraction);
  p.highlight_fraction = static_cast<float>(o.highlight_fraction);
  p.specular_cone_drops = std::max(0, o.specular_cone_drops);
  p.fast_path = !o.scalar_pass;
  p.specular_cone_cos = o.selection == Selection::kRobust && o.specular_cone_deg > 0.0
                            ? static_cast<float>(std::cos(o.specular_cone_deg * M_PI / 180.0))
                            : 1.0f;
  switch (o.selection) {
    case Selection::kNone:  // plain least squares over every usable light
      p.apply_w1 = false;
      p.residual_rejection = false;
      p.enforce_min_kept = false;
      p.paper_average = true;
      break;
    case Selection::kPaperRule:  // §3.2 as published, eq. (6) averaged as published
      p.apply_w1 = true;
      p.residual_rejection = false;
      p.enforce_min_kept = false;
      p.paper_average = true;
      break;
    case Selection::kRobust:
      p.apply_w1 = o.robust_use_w1;
      p.residual_rejection = o.residual_rejection;
      p.enforce_min_kept = o.enforce_min_kept;
      p.paper_average = false;
      break;
  }
  return p;
}

Result<PassCounts> RunPhotometricPass(const FlatFieldSetup& s, const SelectionParams& params,
                                      const ReflectanceStep& refl, int threads, PassOutputs& out) {
  if (!out.archive || !out.quality) {
    return MakeError(ErrorCode::kInternal, "photometric pass without outputs");
  }
  auto& ar = *out.archive;
  auto& q = *out.quality;
  if (!ar.normal_x.SameSize(s.frames.empty() ? imaging::ImageF() : ar.normal_x) ||
      ar.normal_x.width() != s.width || ar.normal_x.height() != s.height ||
      q.kept_count.width() != s.width || q.kept_count.height() != s.height) {
    return MakeError(ErrorCode::kInternal, "photometric pass outputs not allocated to the stack size");
  }
  if (out.rho_prime && (out.rho_prime->width() != s.width || out.rho_prime->height() != s.height ||
                        out.rho_prime->channels() != 3)) {
    return MakeError(ErrorCode::kInternal, "photometric pass: rho_prime must be width × height × 3");
  }

  // Distant lights: one eager cache of every kept subset, shared read-only.
  const SubsetSolver shared_solver(s.centre_directions,
                                   s.near_lights ? SubsetSolver::Fill::kLazy : SubsetSolver::Fill::kEager);
  const bool per_thread_solver = s.near_lights || !shared_solver.cached();
  TileConstants global_tile;
  if (!s.near_lights) FillTile(s, 0.5 * s.width, 0.5 * s.height, global_tile);

  // Distant lamps: the eager cache flattened for the vectorised selection (fast_select.cpp);
  // near lamps build one table per tile in run_band (BuildTileSelectionTable).
  FastSelectionTable selection_table;
  if (!s.near_lights) BuildFastSelectionTable(s, params, shared_solver, selection_table);

  tbb::enumerable_thread_specific<SubsetSolver> local_solvers(
      [&] { return SubsetSolver(s.centre_directions, SubsetSolver::Fill::kLazy); });
  // One candidate list per band: concatenated in band order they are sorted by (y, x) without
  // a global sort (which cost ~0.3 s single-threaded for 2.7 M candidates at 24 MP).
  std::vector<std::vector<SpecularCandidate>> band_candidates(out.candidates ? static_cast<size_t>((s.height + s.tile_px - 1) / s.tile_px) : 0);
  tbb::combinable<PassCounts> counts;
  const int band_rows = s.tile_px;
  const int bands = (s.height + band_rows - 1) / band_rows;

  auto run_band = [&](int band) {
    SubsetSolver* solver = per_thread_solver ? &local_solvers.local()
                                             : const_cast<SubsetSolver*>(&shared_solver);
    std::vector<SpecularCandidate> no_candidates;
    auto& cands = out.candidates ? band_candidates[static_cast<size_t>(band)] : no_candidates;
    PassCounts& pc = counts.local();
    PixelSamples ps;
    TileConstants tile_storage;
    FastPathTile fast;
    std::unique_ptr<FastBlock> block;
    // Near lamps: the vectorised selection's table, rebuilt per tile from the tile's solver.
    FastSelectionTable tile_table;
    FastSelectionTable* table = &selection_table;
    const int y0 = band * band_rows;
    const int y1 = std::min(s.height, y0 + band_rows);
    if (out.candidates) {  // at most one per grid pixel of the band: no regrowth
      const int st = out.specular_stride;
      cands.reserve(static_cast<size_t>((band_rows + st - 1) / st) * static_cast<size_t>((s.width + st - 1) / st));
    }
    const int tile_cols = s.near_lights ? s.tile_px : s.width;
    for (int x0 = 0; x0 < s.width; x0 += tile_cols) {
      const int x1 = std::min(s.width, x0 + tile_cols);
      const TileConstants* tile = &global_tile;
      if (s.near_lights) {
        FillTile(s, 0.5 * (x0 + x1), 0.5 * (y0 + y1), tile_storage);
        solver->Reset(tile_storage.directions);
        tile = &tile_storage;
      }
      PrepareFastPathTile(s, params, refl, *tile, *solver, fast);
      if (fast.enabled && !block) block = std::make_unique<FastBlock>();
      if (s.near_lights) {
        BuildTileSelectionTable(s, params, fast, *solver, tile_table);
        table = &tile_table;
      }
      for (int y = y0; y < y1; ++y) {
        // Outputs are written straight into the archive and quality planes through row
        // pointers (no per-pixel index arithmetic or temporaries).
        float* nx_row = ar.normal_x.row(y);
        float* ny_row = ar.normal_y.row(y);
        float* s0_row = ar.coefficients[0].row(y);
        float* s1_row = ar.coefficients[1].row(y);
        float* s2_row = ar.coefficients[2].row(y);
        float* conf_row = ar.confidence.row(y);
        uint8_t* kept_row = q.kept_count.row(y);
        float* cond_row = q.sqrt_cond.row(y);
        uint8_t* flags_row = q.flags.row(y);
        float* rho_row = out.rho_prime ? out.rho_prime->row(y) : nullptr;
        const bool spec_row = out.specular_normals && y % out.specular_stride == 0;
        auto write = [&](int x, const PixelResult& r) {
          nx_row[x] = r.n[0];
          ny_row[x] = r.n[1];
          s0_row[x] = r.sigma[0];
          s1_row[x] = r.sigma[1];
          s2_row[x] = r.sigma[2];
          conf_row[x] = r.q;
          kept_row[x] = static_cast<uint8_t>(std::min(r.kept, 255));
          cond_row[x] = r.sqrt_cond;
          flags_row[x] = r.flags;
          if (rho_row) {
            for (int c = 0; c < 3; ++c) rho_row[3 * x + c] = r.rho[c];
          }
          if (spec_row && x % out.specular_stride == 0) {
            for (int c = 0; c < 3; ++c)
              out.specular_normals->at(x / out.specular_stride, y / out.specular_stride, c) = r.n[c];
          }
        };
        auto candidate = [&](int x, const PixelSamples& samples, const PixelResult& r) {
          if (out.candidates && r.valid && x % out.specular_stride == 0 && y % out.specular_stride == 0) {
            SpecularCandidate c;
            if (ExtractHighlight(tile->directions, s.lights, refl, samples, r, out.candidate_floor, c)) {
              c.x = x / out.specular_stride;
              c.y = y / out.specular_stride;
              cands.push_back(c);
            }
          }
        };
        // The scalar path: every pixel the fast path did not finish (or all of them); `loaded`:
        // ps already holds this pixel's samples.
        auto scalar_pixel = [&](int x, bool loaded) {
          PixelResult r;
          if (loaded || InMask(s, x, y)) {
            if (!loaded) LoadSamples(s, params, *tile, x, y, ps);
            SolvePixel(params, tile->directions, s.lights, *solver, ps, r);
            SolveReflectance(params, tile->directions, s.lights, refl, ps, r);
            ++pc.pixels;
            pc.invalid += r.valid ? 0 : 1;
            pc.saturated += (r.flags & kFlagSaturated) ? 1 : 0;
            pc.shadowed += (r.flags & kFlagShadow) ? 1 : 0;
            pc.highlight += (r.flags & kFlagHighlight) ? 1 : 0;
            pc.bounded_reflectance += r.bounded ? 1 : 0;
            pc.kept_sum += r.kept;
            candidate(x, ps, r);
          } else {
            r.flags = kFlagInvalid;
          }
          write(x, r);
        };
        if (!fast.enabled) {
          for (int x = x0; x < x1; ++x) scalar_pixel(x, false);
          continue;
        }
        for (int xb = x0; xb < x1; xb += kFastBlock) {
          const int n = std::min(kFastBlock, x1 - xb);
          RunFastBlock(s, fast, xb, n, y, *block);
          if (table->enabled) RunSelectionBlock(fast, *table, n, *block);
          const FastBlock& b = *block;
          // Plain (vectorised) stores of every pixel of the block: right for those the fast
          // path finished (all lights kept, no flag) or the selection finished; the scalar
          // path below overwrites the others.
          const int32_t lights = s.lights;
          const float clean_cond = fast.reported_sqrt_cond;
          for (int i = 0; i < n; ++i) {
            const int x = xb + i;
            nx_row[x] = b.n[0][i];
            ny_row[x] = b.n[1][i];
            s0_row[x] = b.sigma[0][i];
            s1_row[x] = b.sigma[1][i];
            s2_row[x] = b.sigma[2][i];
            conf_row[x] = b.q[i];
            kept_row[x] = static_cast<uint8_t>(b.clean[i] ? lights : b.kept[i]);
            flags_row[x] = static_cast<uint8_t>(b.clean[i] ? 0 : b.flags[i]);
            cond_row[x] = b.clean[i] ? clean_cond : b.sqrt_cond[i];
          }
          const bool extras = rho_row || spec_row || out.candidates;
          for (int i = 0; i < n; ++i) {
            const int x = xb + i;
            if (!b.clean[i] && !b.selected[i]) {
              if (b.samples_ok[i]) CopySamples(b, i, s.lights, ps);
              scalar_pixel(x, b.samples_ok[i] != 0);
              continue;
            }
            ++pc.pixels;
            if (b.clean[i]) {
              ++pc.fast_path;
              pc.kept_sum += lights;
            } else {  // lights dropped by the cone or residual step (fast_select.cpp)
              ++pc.fast_selection;
              pc.shadowed += (b.flags[i] & kFlagShadow) ? 1 : 0;
              pc.highlight += (b.flags[i] & kFlagHighlight) ? 1 : 0;
              pc.kept_sum += b.kept[i];
            }
            if (!extras) continue;
            PixelResult r;
            for (int c = 0; c < 3; ++c) {
              r.n[c] = b.n[c][i];
              r.rho[c] = b.rho[c][i];
              r.sigma[c] = b.sigma[c][i];
            }
            r.q = b.q[i];
            r.kept = kept_row[x];
            r.flags = flags_row[x];
            r.sqrt_cond = cond_row[x];
            r.valid = true;
            write(x, r);
            if (out.candidates && x % out.specular_stride == 0 && y % out.specular_stride == 0) {
              CopySamples(b, i, s.lights, ps);
              candidate(x, ps, r);
            }
          }
        }
      }
    }
    // Thread scheduling must not change the fit: (y, x) order.  Distant lamps already give it
    // (rows in order); near lamps walk the band tile by tile.
    if (s.near_lights) {
      std::sort(cands.begin(), cands.end(), [](const SpecularCandidate& a, const SpecularCandidate& b) {
        return a.y != b.y ? a.y < b.y : a.x < b.x;
      });
    }
  };

  tbb::task_arena arena(threads > 0 ? threads : tbb::task_arena::automatic);
  arena.execute([&] {
    tbb::parallel_for(tbb::blocked_range<int>(0, bands, 1), [&](const tbb::blocked_range<int>& range) {
      for (int b = range.begin(); b < range.end(); ++b) run_band(b);
    });
  });

  PassCounts total;
  counts.combine_each([&](const PassCounts& c) {
    total.pixels += c.pixels;
    total.invalid += c.invalid;
    total.saturated += c.saturated;
    total.shadowed += c.shadowed;
    total.highlight += c.highlight;
    total.bounded_reflectance += c.bounded_reflectance;
    total.fast_path += c.fast_path;
    total.fast_selection += c.fast_selection;
    total.kept_sum += c.kept_sum;
  });
  if (out.candidates) {
    size_t total_candidates = out.candidates->size();
    for (const auto& v : band_candidates) total_candidates += v.size();
    out.candidates->reserve(total_candidates);
    for (auto& v : band_candidates) out.candidates->insert(out.candidates->end(), v.begin(), v.end());
  }
  return total;
}

}  // namespace impasto::estimator
