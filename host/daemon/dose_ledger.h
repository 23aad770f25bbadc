// The light-dose ledger: what each job exposed the painting to, per lamp, as JSON lines
// appended (and fsync'd) to <output>/dose.jsonl.  Conservators budget a painting's exposure
// in lux·hours (CIE 157:2004 "Control of damage to museum objects by optical radiation");
// the ledger keeps lux·s per lamp so sums over jobs and lamps are exact.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "common/result.h"

namespace impasto::daemon {

struct LampExposure {
  std::string lamp;                    // bundle lamp name
  int rig_lamp = 0;                    // controller lamp index
  double on_ms = 0.0;                  // host-measured: SetLamp(on) acknowledged -> SetLamp(off) acknowledged
  std::optional<double> controller_on_ms;  // the controller's own dose counter (GET_DOSE) delta
  std::optional<double> illuminance_lux;   // the bundle's figure at the canvas centre
};

// lux·s = E × t: the bundle's illuminance times the on-time, the longer of the host's and
// the controller's counts.  nullopt without an illuminance.
std::optional<double> LuxSeconds(const LampExposure& e);

// Appends one line per lamp: {"t","job","calibration_version","lamp","rig_lamp","on_ms",
// "controller_on_ms","illuminance_lux","lux_s"}.
Status AppendDose(const std::filesystem::path& ledger, const std::string& job,
                  const std::string& calibration_version,
                  const std::vector<LampExposure>& exposures);

}  // namespace impasto::daemon
