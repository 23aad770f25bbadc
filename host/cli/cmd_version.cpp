// `impasto version` — the build's version and where it looks for its data.
#include <CLI/CLI.hpp>
#include <cstdio>

#include "cli/command.h"
#include "common/paths.h"

namespace impasto::cli {

void Register_version(CLI::App& app, CommandContext& ctx) {
  auto* sub = app.add_subcommand("version", "Print the version and the data directories in use");
  sub->callback([&ctx] {
    std::printf("impasto %s\n", IMPASTO_VERSION);
    std::printf("calibration data: %s\n", CalibrationDataDir().string().c_str());
    auto shared = SharedDataDir();
    std::printf("shared test data: %s\n", shared ? shared->string().c_str() : "(absent)");
    ctx.exit_code = 0;
  });
}

}  // namespace impasto::cli
