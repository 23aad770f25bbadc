// The near-lamp tile bound (EstimatorOptions::tile_direction_error_deg) against speed and
// accuracy, on a stack from disk; the CLI has no flag for the bound, so this driver runs
// Estimate() once per bound and writes each archive and report for `impasto evaluate`:
//   impasto_tile_bound_bench STACK OUT_DIR [--bounds 0.02,0.05,0.1,0.2] [--threads N]
//                            [--scalar]
// writes OUT_DIR/tile_<bound>.exr and OUT_DIR/tile_<bound>.json (the estimator's report) and
// prints one line per bound (tile size, pass ms, µs per pixel, fast-path shares).  The table
// in docs/estimator.md "Near lamps: the tile bound" was measured with it.
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "archive/archive.h"
#include "common/atomic_file.h"
#include "estimator/estimator.h"
#include "imaging/stack_io.h"

namespace {

int Fail(const std::string& what) {
  std::fprintf(stderr, "impasto_tile_bound_bench: %s\n", what.c_str());
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 3) {
    return Fail("usage: impasto_tile_bound_bench STACK OUT_DIR [--bounds a,b,...] [--threads N] [--scalar]");
  }
  const std::filesystem::path stack_path = argv[1];
  const std::filesystem::path out_dir = argv[2];
  std::vector<double> bounds = {0.02, 0.05, 0.1, 0.2};
  int threads = 0;
  bool scalar = false;
  for (int i = 3; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--bounds") && i + 1 < argc) {
      bounds.clear();
      std::stringstream ss(argv[++i]);
      std::string item;
      while (std::getline(ss, item, ',')) {
        char* end = nullptr;
        const double v = std::strtod(item.c_str(), &end);
        if (end == item.c_str() || *end != '\0') return Fail("--bounds: '" + item + "' is not a number");
        bounds.push_back(v);
      }
    } else if (!std::strcmp(argv[i], "--threads") && i + 1 < argc) {
      threads = std::atoi(argv[++i]);
    } else if (!std::strcmp(argv[i], "--scalar")) {
      scalar = true;
    } else {
      return Fail(std::string("unknown argument '") + argv[i] + "'");
    }
  }
  auto stack = impasto::imaging::ReadStack(stack_path);
  if (!stack.ok()) return Fail(stack.error().where + ": " + stack.error().message);
  std::error_code ec;
  std::filesystem::create_directories(out_dir, ec);
  if (ec) return Fail(out_dir.string() + ": " + ec.message());
  for (const double bound : bounds) {
    impasto::estimator::EstimatorOptions opt;
    opt.tile_direction_error_deg = bound;
    opt.threads = threads;
    opt.scalar_pass = scalar;
    auto r = impasto::estimator::Estimate(*stack, opt);
    if (!r.ok()) return Fail(r.error().where + ": " + r.error().message);
    char name[64];
    std::snprintf(name, sizeof(name), "tile_%g", bound);
    const auto exr = out_dir / (std::string(name) + ".exr");
    const auto json = out_dir / (std::string(name) + ".json");
    if (auto s = impasto::archive::WriteArchive(r->archive, exr); !s.ok()) {
      return Fail(exr.string() + ": " + s.error().message);
    }
    if (auto s = impasto::WriteFileAtomically(json, r->report_json + "\n"); !s.ok()) {
      return Fail(json.string() + ": " + s.error().message);
    }
    const auto j = nlohmann::json::parse(r->report_json);
    const auto& geo = j["modelled"]["light_geometry"];
    const double pass_ms = j["timings_ms"].value("photometric_pass_ms", 0.0);
    const double pixels = j["counts"].value("pixels", 0.0);
    std::printf("bound %.3g deg: tile %d px (max error %.4f deg), pass %.0f ms (%.3f us/px), total %.0f ms, "
                "fast_path %.1f %%, fast_selection %.1f %% -> %s\n",
                bound, geo.value("tile_px", 0), geo.value("max_direction_error_deg", 0.0), pass_ms,
                pixels > 0 ? 1e3 * pass_ms / pixels : 0.0, j["timings_ms"].value("total_ms", 0.0),
                pixels > 0 ? 100.0 * j["counts"].value("fast_path", 0.0) / pixels : 0.0,
                pixels > 0 ? 100.0 * j["counts"].value("fast_selection", 0.0) / pixels : 0.0, exr.c_str());
  }
  return 0;
}
