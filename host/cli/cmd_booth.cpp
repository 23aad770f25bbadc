// `impasto booth resume NAME | clear  (--config booth.json | --spool DIR)` — an operator's
// hand on the running booth through its spool (docs/daemon.md, "Operator commands").
//
// The daemon owns the lamp controller's port exclusively, so these never talk to the
// controller: `resume` moves an interrupted job back into the queue marked to take only its
// missing frames; `clear` leaves a request the daemon acts on at its next tick (it clears its
// own fault latch and, when the controller latched, the controller's shutdown).
#include <CLI/CLI.hpp>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>

#include "cli/command.h"
#include "common/atomic_file.h"
#include "daemon/config.h"
#include "daemon/journal.h"
#include "daemon/spool.h"

namespace impasto::cli {
namespace {

struct BoothArgs {
  std::string config;
  std::string spool;
  std::string job;
};

Result<std::filesystem::path> SpoolRoot(const BoothArgs& args) {
  if (!args.spool.empty()) return std::filesystem::path(args.spool);
  if (args.config.empty()) {
    return MakeError(ErrorCode::kInvalidArgument, "give --config booth.json or --spool DIR", "booth");
  }
  IMPASTO_ASSIGN_OR_RETURN(daemon::DaemonConfig c, daemon::LoadConfig(args.config));
  return c.spool;
}

Status Resume(const BoothArgs& args) {
  IMPASTO_ASSIGN_OR_RETURN(std::filesystem::path root, SpoolRoot(args));
  IMPASTO_ASSIGN_OR_RETURN(daemon::Spool spool, daemon::Spool::Open(root));
  IMPASTO_RETURN_IF_ERROR(spool.Resume(args.job));
  std::printf("job %s queued again; only its missing frames will be taken (and a fresh dark frame)\n",
              args.job.c_str());
  return OkStatus();
}

Status Clear(const BoothArgs& args) {
  IMPASTO_ASSIGN_OR_RETURN(std::filesystem::path root, SpoolRoot(args));
  const std::filesystem::path dir = root / "requests";
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) return MakeError(ErrorCode::kIo, "cannot create the requests folder: " + ec.message(), dir.string());
  IMPASTO_RETURN_IF_ERROR(WriteFileAtomically(dir / "clear_fault", daemon::UtcNow() + "\n"));
  std::printf("clear-fault requested: impastod acts on it within one poll period "
              "(see spool/journal.jsonl: clear_requested)\n");
  return OkStatus();
}

}  // namespace

void Register_booth(CLI::App& app, CommandContext& ctx) {
  auto args = std::make_shared<BoothArgs>();
  auto* booth = app.add_subcommand("booth", "Operator commands for the running booth (impastod)");
  booth->add_option("--config", args->config, "impastod's configuration (for its spool folder)");
  booth->add_option("--spool", args->spool, "The spool folder itself");
  booth->require_subcommand(1);
  auto* resume = booth->add_subcommand(
      "resume", "Queue an interrupted job again; only its missing frames are taken");
  resume->add_option("name", args->job, "The job (NAME or NAME.json in spool/interrupted/)")->required();
  resume->fallthrough();  // --config / --spool may follow the subcommand
  resume->callback([&ctx, args] {
    Status s = Resume(*args);
    if (!s.ok()) return ReportError(ctx, "booth resume", s.error());
    ctx.exit_code = 0;
  });
  booth->add_subcommand("clear", "Clear the booth's fault (and a latched controller) once you have looked")
      ->fallthrough()
      ->callback([&ctx, args] {
        Status s = Clear(*args);
        if (!s.ok()) return ReportError(ctx, "booth clear", s.error());
        ctx.exit_code = 0;
      });
}

}  // namespace impasto::cli
