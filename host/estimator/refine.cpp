// RefineWithSpecular: see refine.h.  Only pixels that dropped a highlight are touched.
#include "estimator/refine.h"

#include <cmath>

#include <tbb/combinable.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include "estimator/selection.h"
#include "render/reflection.h"

namespace impasto::estimator {

namespace {

constexpr int kIterations = 4;  // fixed-point steps; the lobe term changes little per step

// The lobe's contribution to I′_j in white-board units: β D F G / cos θ_v (eq. 10 after the
// board division of eq. 6; the specular colour is the lamp's, 1 in every channel).
double LobeTerm(const Eigen::Vector3d& n, const Eigen::Vector3f& l, const archive::SpecularLobe& lobe) {
  const render::TsGeometry g = render::ComputeTsGeometry(n, l.cast<double>(), Eigen::Vector3d(0, 0, 1));
  return render::TsSpecularFactor(g, lobe.gamma_rad, lobe.beta, lobe.refractive_index);
}

}  // namespace

Result<RefineCounts> RefineWithSpecular(const FlatFieldSetup& s, const SelectionParams& params,
                                        const ReflectanceStep& refl, const archive::SpecularLobe& lobe,
                                        int threads, archive::Archive& ar, Quality& quality) {
  if (!lobe.present) return MakeError(ErrorCode::kInvalidArgument, "no specular lobe to refine with");
  struct Local {
    RefineCounts c;
    double change_sum = 0.0;
  };
  tbb::combinable<Local> locals;
  auto run_rows = [&](int y0, int y1) {
    Local& loc = locals.local();
    PixelSamples ps;
    TileConstants tile;
    SubsetSolve sol;
    uint8_t flags_in[kMaxLights];
    for (int y = y0; y < y1; ++y) {
      for (int x = 0; x < s.width; ++x) {
        const uint8_t f = quality.flags.at(x, y);
        if (!(f & kFlagHighlight) || (f & kFlagInvalid)) continue;
        ++loc.c.candidates;
        FillTile(s, x + 0.5, y + 0.5, tile);
        LoadSamples(s, params, tile, x, y, ps);
        SubsetSolver solver(tile.directions, SubsetSolver::Fill::kLazy);
        PixelResult base;
        SolvePixel(params, tile.directions, s.lights, solver, ps, base);
        if (!base.valid) continue;
        // Re-admit every dropped sample that is not clipped, unusable or in the noise.
        int count = 0;
        for (int j = 0; j < s.lights; ++j) {
          flags_in[j] = base.kept_flags[j] ||
                        (!ps.saturated[j] && !ps.unusable[j] && !ps.below_floor[j] &&
                         ps.g[j] > params.w2 * base.albedo);
          count += flags_in[j];
        }
        ComputeSubsetSolve(tile.directions, flags_in, sol);
        if (!sol.solvable) continue;
        Eigen::Vector3d n(base.n[0], base.n[1], base.n[2]);
        double lobe_j[kMaxLights];
        Eigen::Vector3d b = Eigen::Vector3d::Zero();
        for (int it = 0; it < kIterations; ++it) {
          b.setZero();
          for (int j = 0; j < s.lights; ++j) {
            if (!flags_in[j]) continue;
            lobe_j[j] = LobeTerm(n, tile.directions[static_cast<size_t>(j)], lobe);
            const double gj = ps.g[j] - lobe_j[j];
            for (int r = 0; r < 3; ++r) b(r) += sol.pinv[static_cast<size_t>(r * s.lights + j)] * gj;
          }
          if (!(b.norm() > 1e-6) || !b.allFinite()) break;
          n = b.normalized();
          if (n.z() < 0.0) break;
        }
        if (!(b.norm() > 1e-6) || !n.allFinite() || n.z() < 0.0) continue;
        // Accept only when the lobe explains the highlight: residual no worse than the plain fit.
        double ss = 0.0;
        for (int j = 0; j < s.lights; ++j) {
          if (!flags_in[j]) continue;
          const double e = ps.g[j] - LobeTerm(n, tile.directions[static_cast<size_t>(j)], lobe) -
                           b.dot(tile.directions[static_cast<size_t>(j)].cast<double>());
          ss += e * e;
        }
        const double rms_rel = std::sqrt(ss / count) / b.norm();
        if (rms_rel > std::max(static_cast<double>(base.rms_relative) * 1.05, 0.5 * params.outlier_fraction)) continue;
        // Reflectance with the lobe removed from every channel of every included sample.
        PixelSamples corrected = ps;
        for (int j = 0; j < s.lights; ++j) {
          if (!flags_in[j]) continue;
          const double lj = LobeTerm(n, tile.directions[static_cast<size_t>(j)], lobe);
          for (int c = 0; c < 3; ++c) corrected.f[j][c] = static_cast<float>(ps.f[j][c] - lj);
        }
        PixelResult r = base;
        for (int c = 0; c < 3; ++c) r.n[c] = static_cast<float>(n(c));
        for (int j = 0; j < s.lights; ++j) r.kept_flags[j] = flags_in[j];
        r.kept = count;
        r.albedo = static_cast<float>(b.norm());
        r.sqrt_cond = sol.sqrt_cond;
        r.rms_relative = static_cast<float>(rms_rel);
        SolveReflectance(params, tile.directions, s.lights, refl, corrected, r);
        if (!r.valid) continue;
        r.q = Confidence(count, r.sqrt_cond, r.rms_relative);
        const double dot = std::clamp(n.dot(Eigen::Vector3d(base.n[0], base.n[1], base.n[2])), -1.0, 1.0);
        loc.change_sum += std::acos(dot) * 180.0 / M_PI;
        ++loc.c.refined;
        ar.normal_x.at(x, y) = r.n[0];
        ar.normal_y.at(x, y) = r.n[1];
        for (int k = 0; k < 3; ++k) ar.coefficients[static_cast<size_t>(k)].at(x, y) = r.sigma[k];
        ar.confidence.at(x, y) = r.q;
        quality.kept_count.at(x, y) = static_cast<uint8_t>(count);
        quality.sqrt_cond.at(x, y) = r.sqrt_cond;
      }
    }
  };
  tbb::task_arena arena(threads > 0 ? threads : tbb::task_arena::automatic);
  arena.execute([&] {
    tbb::parallel_for(tbb::blocked_range<int>(0, s.height, 16), [&](const tbb::blocked_range<int>& r) {
      run_rows(r.begin(), r.end());
    });
  });
  RefineCounts total;
  double change = 0.0;
  locals.combine_each([&](const Local& l) {
    total.candidates += l.c.candidates;
    total.refined += l.c.refined;
    change += l.change_sum;
  });
  total.mean_change_deg = total.refined > 0 ? change / total.refined : 0.0;
  return total;
}

}  // namespace impasto::estimator
