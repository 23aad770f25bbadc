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

// The booth's own GPIO (docs/daemon.md "Door, status light, trigger").  Levels are the
// line's electrical level; active_low says the line is low when active (door open, light
// lit, trigger asserted).
struct GpioLine {
  std::string chip;         // gpio.chip unless the line names its own
  unsigned line = 0;        // offset on the chip
  bool active_low = false;
};

struct GpioConfig {
  // "gpiochip0", "/dev/gpiochip0", a chip label, or "fake:DIR" (file lines for tests,
  // io/gpio_lines.h; DIR resolved like other paths).
  std::string chip;
  std::optional<GpioLine> door;     // input: the door switch
  std::optional<GpioLine> light;    // output: the status light
  std::optional<GpioLine> trigger;  // output: a camera's hardware trigger (host-timed)
  int poll_ms = 5;                  // BoothGpio's own thread samples the door this often
  int door_debounce_ms = 20;        // a door level counts once it held this long
  int door_open_limit_s = 600;      // a capture held longer than this by an open door fails
};

// ---- Hardware-timed steps (docs/daemon.md "Hardware-timed steps").
// Where the camera's trigger input is wired: nowhere (it free-runs; the daemon switches lamps
// by SET_LAMP and times them itself), or to the lamp controller, whose sequencer then times
// lamp-on, settle, trigger and X-sync for each step (firmware/core/sequencer.h).
enum class CameraTrigger { kNone, kController };

// A lamp's calibrated current band, checked against the current the controller measured once
// the lamp settled.  No bundle carries one yet, so the default is the firmware's nominal
// 150 W lamp (6250 mA, FW_LAMP_NOMINAL_MA) +-25 %, the margin of its own over-current band.
struct CurrentBand {
  int min_ma = 4700;
  int max_ma = 7800;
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
  std::optional<GpioConfig> gpio;      // absent: no GPIO (the controller's interlock only)
  // Hardware-timed steps: camera_trigger, the trigger pulse, the X-sync window from the
  // trigger edge (the camera's exposure plus its trigger latency), and current bands.
  CameraTrigger camera_trigger = CameraTrigger::kNone;
  int trigger_pulse_us = 1000;
  int xsync_timeout_ms = 1000;
  CurrentBand default_current;
  std::map<std::string, CurrentBand> lamp_current;  // by bundle lamp name, overrides the default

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
// The current band for a lamp: its own entry in lamp_current_ma, else the default.
CurrentBand CurrentBandFor(const DaemonConfig& config, const std::string& lamp_name);

// Checks the camera string's form: "sim:DIR", "v4l2:/dev/...", "libcamera:ID".
Status ValidateCameraSpec(const std::string& spec, const std::string& where);

}  // namespace impasto::daemon
