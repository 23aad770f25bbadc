// Writes a simulation to disk: the stack (imaging::WriteStack: manifest.json + 16-bit
// frames) and truth/ (docs/simulator.md).  Everything goes to a temporary sibling directory
// that is renamed into place at the end, so a failure never leaves a half stack under the
// requested name.
#pragma once

#include <filesystem>

#include "common/result.h"
#include "sim/simulate.h"

namespace impasto::sim {

struct OutputOptions {
  bool overwrite = false;  // replace an existing directory (only after the new one is complete)
};

Status WriteSimulation(const Simulation& sim, const std::filesystem::path& out_dir,
                       const OutputOptions& options = {});

// The truth/ folder alone, into `truth_dir` (used by WriteSimulation).
Status WriteTruth(const Simulation& sim, const std::filesystem::path& truth_dir);

}  // namespace impasto::sim
