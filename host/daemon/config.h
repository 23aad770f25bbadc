// impastod's configuration: one JSON file (docs/daemon.md lists every key).  Unknown keys and
// values of the wrong type or range are errors naming the key, so a typo in an overnight
// booth's configuration stops the daemon at start rather than silently using a default.
#pragma once

#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "common/result.h"

namespace impasto::daemon {

// How long a lamp stays on around its frame.  settle_ms: lamp on -> frame requested (the
// lamp's output and the sensor must be stable); exposure_ms: the lamp is held on at least this
// long after the frame was requested (covers the camera's exposure).
struct LampTiming {
  int settle_ms = 200;
  int exposure_ms = 100;
};

struct DaemonConfig {
  std::filesystem::path source;        // the file it was read from ("" when parsed from text)
  std::string rig;                     // "unix:PATH", "tcp:HOST:PORT" or a serial device
  std::string camera;                  // "sim:STACK_DIR", "v4l2:/dev/videoN", "libcamera:ID"
  std::filesystem::path calibration;   // bundle root (its `current` is used) or a version dir
  std::filesystem::path spool;         // incoming/ running/ done/ failed/ journal.jsonl
  std::filesystem::path output;        // <output>/<job>/painting.exr, preview.png; dose.jsonl
  // The Modbus panel (protocol/modbus.md): address and port (0 = no panel), the peers that may
  // write (IP or CIDR strings; empty = read-only), the connection limit and idle timeout.
  std::string modbus_address = "127.0.0.1";
  int modbus_port = 1502;
  std::vector<std::string> modbus_allow_write = {"127.0.0.1/32", "::1/128"};
  int modbus_max_connections = 16;
  int modbus_idle_timeout_s = 60;
  LampTiming default_timing;
  std::map<std::string, LampTiming> lamp_timing;  // by bundle lamp name, overrides the default
  int heartbeat_ms = 250;              // rig heartbeat period (firmware allows 4 missed)
  int poll_ms = 100;                   // event-loop period: panel publish, spool scan
  bool auto_run = true;                // false: jobs wait for the panel's start_request
  int frame_timeout_ms = 3000;         // camera CaptureFrame timeout
  int rig_max_attempts = 4;            // command retransmissions before the link is declared lost
  double max_saturated_fraction = 0.01;  // of a lamp frame's samples at/above saturation
  double min_signal_fraction = 0.01;   // lamp frame mean above black, as a fraction of range
  double max_dark_fraction = 0.05;     // dark frame mean above black, as a fraction of range
  int estimator_threads = 0;           // 0 = all cores
  std::string preview_illuminant = "D65";
  // Light-dose budgets in lux·h (1 lux·h = 3600 lux·s), checked against the dose ledger
  // before a job lights any lamp: an artwork's own entry, else the default, else none.
  std::optional<double> default_budget_lux_h;          // dose_budget.default_lux_h
  std::map<std::string, double> artwork_budget_lux_h;  // dose_budget.artworks, by artwork id
  int fault_latch_after = 2;           // one failure cause on N jobs in a row stops the queue
  double min_free_mb = 256.0;          // free space needed under `output` before a job is claimed
  int frame_retries = 2;               // retakes of a frame whose step a controller event spoilt

  // The budget that applies to `artwork`; nullopt = none.
  std::optional<double> BudgetLuxH(const std::string& artwork) const;
};

// Parses JSON text.  `where` names the source in errors ("impastod.json").  Relative paths are
// resolved against `base_dir`.
Result<DaemonConfig> ParseConfig(const std::string& json_text, const std::string& where,
                                 const std::filesystem::path& base_dir);
Result<DaemonConfig> LoadConfig(const std::filesystem::path& path);

// The timing for a lamp: its own entry, else the default.
LampTiming TimingFor(const DaemonConfig& config, const std::string& lamp_name);

// Checks the camera string's form: "sim:DIR", "v4l2:/dev/...", "libcamera:ID".
Status ValidateCameraSpec(const std::string& spec, const std::string& where);

}  // namespace impasto::daemon
