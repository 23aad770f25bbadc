// impasto — the booth's command-line tool.  Each subcommand is thin: parse, call a library,
// report.  See `impasto --help`.
#include <CLI/CLI.hpp>

#include "cli/command.h"
#include "cli/commands.inc"

int main(int argc, char** argv) {
  CLI::App app{"impasto: capture, reconstruct and relight paintings (photometric stereo, "
               "spectral reflectance, Torrance-Sparrow gloss)"};
  app.require_subcommand(1);
  impasto::cli::CommandContext ctx;
  impasto::cli::RegisterAllCommands(app, ctx);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  return ctx.exit_code;
}
