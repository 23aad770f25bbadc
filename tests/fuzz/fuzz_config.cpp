// Fuzzes daemon::ParseConfig, impastod's configuration file.  Invariants beyond "no crash":
//   - a refusal names the file ("impastod.json"), and the key ("impastod.json: poll_ms")
//     unless the text is not a JSON object (config.h: errors name the key);
//   - an accepted configuration holds what the file said for every top-level integer,
//     boolean and fraction key (no silent clamping, wrapping or defaulting);
//   - parsing is deterministic: the same text parses to the same result.
#include <cstddef>
#include <cstdint>
#include <string>

#include <nlohmann/json.hpp>

#include "daemon/config.h"
#include "fuzz_util.h"

namespace {
using impasto::daemon::DaemonConfig;
constexpr const char* kWhere = "impastod.json";

void CheckInts(const nlohmann::json& doc, const DaemonConfig& c) {
  const std::pair<const char*, int> ints[] = {
      {"heartbeat_ms", c.heartbeat_ms},         {"poll_ms", c.poll_ms},
      {"frame_timeout_ms", c.frame_timeout_ms}, {"rig_max_attempts", c.rig_max_attempts},
      {"estimator_threads", c.estimator_threads}, {"fault_latch_after", c.fault_latch_after},
      {"frame_retries", c.frame_retries}};
  for (const auto& [key, value] : ints) {
    if (!doc.contains(key)) continue;
    // Compared as JSON numbers, so a huge unsigned value cannot wrap into range unnoticed.
    FUZZ_CHECK(doc[key] == nlohmann::json(value), std::string("integer key kept: ") + key);
  }
  const std::pair<const char*, double> fractions[] = {
      {"max_saturated_fraction", c.max_saturated_fraction},
      {"min_signal_fraction", c.min_signal_fraction},
      {"max_dark_fraction", c.max_dark_fraction}};
  for (const auto& [key, value] : fractions) {
    if (!doc.contains(key)) continue;
    FUZZ_CHECK(doc[key].get<double>() == value && value >= 0.0 && value <= 1.0,
               std::string("fraction kept: ") + key);
  }
  if (doc.contains("auto_run")) FUZZ_CHECK(doc["auto_run"] == c.auto_run, "auto_run kept");
  FUZZ_CHECK(!c.rig.empty() && !c.camera.empty(), "required keys present");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  const auto config = impasto::daemon::ParseConfig(text, kWhere, "/booth");
  const auto again = impasto::daemon::ParseConfig(text, kWhere, "/booth");
  FUZZ_CHECK(config.ok() == again.ok(), "deterministic");
  if (!config.ok()) {
    const impasto::Error& e = config.error();
    impasto::fuzz::CheckErrorNames(e, kWhere);
    FUZZ_CHECK(e.ToString() == again.error().ToString(), "deterministic error");
    const auto doc = nlohmann::json::parse(text, nullptr, false);
    if (!doc.is_discarded() && doc.is_object()) {
      FUZZ_CHECK(e.where.rfind(std::string(kWhere) + ": ", 0) == 0,
                 "an error in an object names its key: " + e.ToString());
    }
    return 0;
  }
  CheckInts(nlohmann::json::parse(text), config.value());
  return 0;
}
