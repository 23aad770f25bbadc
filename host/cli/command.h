// What every `impasto` subcommand shares: the exit code it sets and how it reports errors.
#pragma once

#include <string>

#include "common/result.h"

namespace CLI {
class App;
}

namespace impasto::cli {

// Exit codes: 0 success, 1 the work failed (bad input, I/O...), 2 bad command line (CLI11).
struct CommandContext {
  int exit_code = 0;
};

// Prints "impasto <command>: error: <where>: <message>" to stderr and sets exit code 1.
void ReportError(CommandContext& ctx, const std::string& command, const Error& error);

}  // namespace impasto::cli
