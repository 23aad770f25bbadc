#include "cli/command.h"

#include <cstdio>

namespace impasto::cli {

void ReportError(CommandContext& ctx, const std::string& command, const Error& error) {
  std::fprintf(stderr, "impasto %s: error: %s\n", command.c_str(), error.ToString().c_str());
  ctx.exit_code = 1;
}

}  // namespace impasto::cli
