// `impasto basis` — build the reflectance basis of eq. (5) by PCA without mean removal
// (METHOD.md §4.1) from one or more reflectance sets, report the share of Σ‖S‖² each
// component captures, and optionally write it (CSV + provenance sidecar) for the simulator
// and the estimator.  To be folded under `impasto calibrate basis` by the lead.
//
//   impasto basis [--set NAME|FILE.csv ...] [--k 3] [--out basis.csv]
//
// Without --set it uses the booth's default sets (rawtoaces190 + cie2017); that run with
// --out calibration/basis/default_basis.csv regenerates the committed default basis.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "cli/command.h"
#include "estimator/basis.h"
#include "estimator/basis_io.h"
#include "spectral/library.h"

namespace impasto::cli {
namespace {

struct BasisFlags {
  std::vector<std::string> sets;
  int k = 3;
  std::string out;
};

Status RunBasis(const BasisFlags& f) {
  const std::vector<std::string> names =
      f.sets.empty() ? std::vector<std::string>{"rawtoaces190", "cie2017"} : f.sets;
  std::vector<spectral::SpectralTable> tables;
  tables.reserve(names.size());
  for (const std::string& name : names) {
    auto table = spectral::LoadReflectanceSet(name);
    if (!table.ok()) {
      Error e = table.error();
      if (e.where.empty()) e.where = "--set " + name;
      return e;
    }
    tables.push_back(std::move(table).value());
  }
  std::vector<const spectral::SpectralTable*> ptrs;
  for (const auto& t : tables) ptrs.push_back(&t);
  IMPASTO_ASSIGN_OR_RETURN(estimator::Basis basis, estimator::BuildPcaBasis(ptrs, f.k));

  std::printf("%s\n", basis.source.c_str());
  double cumulative = 0.0;
  for (int c = 0; c < f.k; ++c) {
    const double v = basis.variance_fraction[static_cast<size_t>(c)];
    cumulative += v;
    std::printf("S%d: %.6f of sum |S|^2 (cumulative %.6f), range %.4f..%.4f\n", c, v,
                cumulative, basis.functions[static_cast<size_t>(c)].Min(),
                basis.functions[static_cast<size_t>(c)].Max());
  }
  if (!f.out.empty()) {
    IMPASTO_RETURN_IF_ERROR(estimator::WriteBasisCsv(basis, f.out));
    std::printf("wrote %s and %s.json\n", f.out.c_str(), f.out.c_str());
  }
  return OkStatus();
}

}  // namespace

void Register_basis(CLI::App& app, CommandContext& ctx) {
  auto flags = std::make_shared<BasisFlags>();
  auto* sub = app.add_subcommand(
      "basis", "Build the reflectance basis (PCA without mean removal, METHOD.md §4.1)");
  sub->add_option("--set", flags->sets,
                  "reflectance set: colorchecker, cie2017, rawtoaces190 or a CSV (name + one "
                  "column per wavelength); repeat to pool sets (default: rawtoaces190 + "
                  "cie2017)");
  sub->add_option("--k", flags->k, "number of components, 1 to 3")->check(CLI::Range(1, 3));
  sub->add_option("--out", flags->out,
                  "write the basis CSV (wavelength_nm,S0,S1,S2) and its .json sidecar");
  sub->callback([flags, &ctx] {
    const Status s = RunBasis(*flags);
    if (!s.ok()) {
      ReportError(ctx, "basis", s.error());
      return;
    }
    ctx.exit_code = 0;
  });
}

}  // namespace impasto::cli
