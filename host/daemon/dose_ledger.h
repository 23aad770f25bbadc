// The light-dose ledger: what each painting (artwork) was exposed to, lamp by lamp, as JSON
// lines appended and fsync'd to <output>/dose.jsonl.  Conservators budget a painting's
// exposure in lux·hours (CIE 157:2004 "Control of damage to museum objects by optical
// radiation"); the ledger keeps lux·s per exposure so sums over jobs and lamps are exact.
//
// An exposure is two lines.  {"record":"on"} is written and fsync'd *before* the lamp is lit;
// {"record":"off"} closes it after the lamp is confirmed off.  A crash in between leaves an
// "on" without its "off"; at the next start CloseOpenExposures charges it up to that moment.
// So the ledger may over-count a painting's light, never under-count it.
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "common/result.h"

namespace impasto::daemon {

// 1 lux·h = 3600 lux·s.
inline constexpr double kLuxSecondsPerLuxHour = 3600.0;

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

// The pre-ledger format, one line per lamp after the whole capture, no artwork:
// {"t","job","calibration_version","lamp","rig_lamp","on_ms","controller_on_ms",
// "illuminance_lux","lux_s"}.  Kept until the job runner writes through DoseLedger; readers
// skip these lines (they name no artwork).
Status AppendDose(const std::filesystem::path& ledger, const std::string& job,
                  const std::string& calibration_version,
                  const std::vector<LampExposure>& exposures);

// What BeginExposure records before a lamp is lit.
struct ExposureStart {
  std::string job;
  std::string artwork;                 // the job's artwork id: the budget this light counts to
  std::string calibration_version;     // the bundle's version_id (where illuminance_lux came from)
  std::string lamp;                    // bundle lamp name
  int rig_lamp = 0;                    // controller lamp index
  std::optional<double> illuminance_lux;  // the bundle's figure; nullopt = dose unknown
};

// One exposure as the ledger holds it: an "on" record joined with its "off", if any.
struct DoseExposure {
  uint64_t id = 0;
  std::string job, artwork, calibration_version, lamp;
  int rig_lamp = 0;
  std::string t;                       // "on" time, UTC ISO 8601
  int64_t t_unix_ms = 0;               // the same, ms since the Unix epoch
  std::optional<double> illuminance_lux;
  bool open = true;                    // no "off" record (yet)
  double on_ms = 0.0;                  // from the "off" record; for an open one, now - start
  std::optional<double> controller_on_ms;
  std::optional<double> lux_s;         // nullopt without an illuminance
  std::string closed_by;               // non-empty when CloseOpenExposures wrote the "off"
};

struct DoseLedgerContents {
  std::vector<DoseExposure> exposures;  // in "on" order
  bool torn_tail = false;               // an incomplete last line was skipped
  int legacy_lines = 0;                 // AppendDose lines (no artwork), skipped
};

// Reads a ledger without writing to it (the CLI).  A malformed line other than the last is an
// error naming "path:line"; so is an "off" without its "on" or an id used twice.
Result<DoseLedgerContents> ReadDoseLedger(const std::filesystem::path& path);

struct ArtworkDose {
  std::string artwork;
  std::vector<DoseExposure> exposures;  // open ones charged up to `now` (on_ms, lux_s)
  double total_lux_s = 0.0;             // over exposures with a known illuminance
  double total_on_ms = 0.0;
  int open_exposures = 0;
  int unknown_dose_exposures = 0;       // without an illuminance: lux_s unknown, not zero
};

// The artwork's exposures from `contents`; open ones are counted at now_unix_ms - start
// (never below zero), the conservative reading while a lamp may still be lit.
ArtworkDose SumArtworkDose(const DoseLedgerContents& contents, const std::string& artwork,
                           int64_t now_unix_ms);

// OK when no budget applies.  Otherwise kOutOfRange when dose.total + planned_lux_s exceeds
// the budget, and kInvalidArgument when the artwork has exposures of unknown dose (no
// illuminance) or planned_lux_s is negative or not finite: a budget cannot be kept against
// an unknown.  Messages name the artwork, the dose so far, the job's planned dose and the
// budget in lux·h.
Status CheckDoseBudget(const ArtworkDose& dose, double planned_lux_s,
                       std::optional<double> budget_lux_h);

int64_t UnixMsNow();

class DoseLedger {
 public:
  DoseLedger() = default;
  ~DoseLedger();
  DoseLedger(const DoseLedger&) = delete;
  DoseLedger& operator=(const DoseLedger&) = delete;

  // Opens (creating) the ledger for appending.  A torn last line (a crash mid-write) is cut
  // off at the last '\n'; it cannot be an "on" whose lamp was lit, because the lamp is lit
  // only after BeginExposure's fsync returned.  Loads the open exposures and the next id.
  Status Open(const std::filesystem::path& path);

  // Appends and fsyncs the "on" record; the caller lights the lamp only when this succeeds.
  // Returns the exposure's id (unique in the file, across restarts).
  Result<uint64_t> BeginExposure(const ExposureStart& start);

  // Appends the "off" record: lux_s = illuminance × max(on_ms, controller_on_ms).
  // kNotFound for an id that is not open.
  Status EndExposure(uint64_t id, double on_ms, std::optional<double> controller_on_ms);

  // At daemon start, before any job: closes every open exposure with on_ms = now - its start
  // and "closed_by": why.  Returns how many it closed.
  Result<int> CloseOpenExposures(int64_t now_unix_ms, const std::string& why);

  // The artwork's history and totals, read from the file (open exposures charged to now).
  Result<ArtworkDose> Artwork(const std::string& artwork) const;

  // Artwork(artwork), then CheckDoseBudget.
  Status CheckBudget(const std::string& artwork, double planned_lux_s,
                     std::optional<double> budget_lux_h) const;

  const std::filesystem::path& path() const { return path_; }
  // Whether Open cut off a torn last line (for the journal).
  bool repaired_torn_tail() const { return repaired_torn_tail_; }

 private:
  Status AppendLocked(const std::string& line);  // one write(2) + fsync; mu_ held

  mutable std::mutex mu_;
  int fd_ = -1;
  std::filesystem::path path_;
  bool repaired_torn_tail_ = false;
  uint64_t next_id_ = 1;
  std::map<uint64_t, DoseExposure> open_;  // "on" without "off", by id
};

}  // namespace impasto::daemon
