// `impasto dose ARTWORK` — a painting's light history from the booth's dose ledger: one line
// per lamp exposure and the total in lux·s and lux·h, with its budget when the daemon's
// configuration gives one.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <memory>
#include <optional>
#include <string>

#include "cli/command.h"
#include "daemon/config.h"
#include "daemon/dose_ledger.h"

namespace impasto::cli {

namespace {

struct DoseArgs {
  std::string artwork;
  std::string ledger;
  std::string config;
};

void PrintExposure(const daemon::DoseExposure& e) {
  std::printf("%s  job %s  lamp %s  on %.1f ms  ", e.t.c_str(), e.job.c_str(), e.lamp.c_str(),
              e.on_ms);
  if (e.lux_s) std::printf("%.3f lux·s", *e.lux_s);
  else std::printf("lux·s unknown (no illuminance)");
  if (e.open) std::printf("  open (lamp may be lit: charged up to now)");
  else if (!e.closed_by.empty())
    std::printf("  closed by %s (charged to then)", e.closed_by.c_str());
  std::printf("\n");
}

Status RunDose(const DoseArgs& a) {
  std::string ledger = a.ledger;
  std::optional<double> budget_lux_h;
  bool have_budget_config = false;
  if (!a.config.empty()) {
    IMPASTO_ASSIGN_OR_RETURN(const daemon::DaemonConfig config, daemon::LoadConfig(a.config));
    ledger = (config.output / "dose.jsonl").string();
    budget_lux_h = config.BudgetLuxH(a.artwork);
    have_budget_config = true;
  }
  if (ledger.empty()) {
    return MakeError(ErrorCode::kInvalidArgument, "give --ledger PATH or --config booth.json",
                     "dose");
  }
  IMPASTO_ASSIGN_OR_RETURN(const daemon::DoseLedgerContents contents,
                           daemon::ReadDoseLedger(ledger));
  if (contents.torn_tail) {
    std::fprintf(stderr,
                 "impasto dose: warning: %s: the last line is incomplete (a write cut off); "
                 "skipped\n",
                 ledger.c_str());
  }
  const daemon::ArtworkDose dose = daemon::SumArtworkDose(contents, a.artwork, daemon::UnixMsNow());
  if (dose.exposures.empty()) {
    std::printf("no exposures recorded for %s in %s\n", a.artwork.c_str(), ledger.c_str());
  } else {
    std::printf("artwork %s: %zu exposures in %s\n", a.artwork.c_str(), dose.exposures.size(),
                ledger.c_str());
    for (const daemon::DoseExposure& e : dose.exposures) PrintExposure(e);
    std::printf("total %.1f ms lit, %.3f lux·s = %.6f lux·h", dose.total_on_ms, dose.total_lux_s,
                dose.total_lux_s / daemon::kLuxSecondsPerLuxHour);
    if (dose.open_exposures > 0) {
      std::printf(", %d still open (counted up to now)", dose.open_exposures);
    }
    if (dose.unknown_dose_exposures > 0) {
      std::printf(", %d of unknown dose NOT included (no illuminance)",
                  dose.unknown_dose_exposures);
    }
    std::printf("\n");
  }
  if (have_budget_config) {
    if (!budget_lux_h) {
      std::printf("budget: none configured for %s\n", a.artwork.c_str());
    } else {
      const double left_lux_h = *budget_lux_h - dose.total_lux_s / daemon::kLuxSecondsPerLuxHour;
      std::printf("budget: %.3f lux·h, %s %.6f lux·h%s\n", *budget_lux_h,
                  left_lux_h >= 0.0 ? "remaining" : "EXCEEDED by",
                  left_lux_h >= 0.0 ? left_lux_h : -left_lux_h,
                  dose.unknown_dose_exposures > 0 ? " (not checkable: doses of unknown size)" : "");
    }
  }
  return OkStatus();
}

}  // namespace

void Register_dose(CLI::App& app, CommandContext& ctx) {
  auto* sub = app.add_subcommand("dose", "Print an artwork's light-dose history and total from "
                                         "the booth's dose ledger");
  auto args = std::make_shared<DoseArgs>();
  sub->add_option("artwork", args->artwork, "Artwork id (as the jobs name it)")->required();
  auto* ledger = sub->add_option("--ledger", args->ledger, "The ledger file (<output>/dose.jsonl)");
  auto* config = sub->add_option("--config", args->config,
                                 "impastod's configuration: its output's dose.jsonl and budgets");
  ledger->excludes(config);
  config->excludes(ledger);
  sub->callback([args, &ctx] {
    const Status s = RunDose(*args);
    if (!s.ok()) ReportError(ctx, "dose", s.error());
  });
}

}  // namespace impasto::cli
