// Dose ledger: "on"/"off" JSON lines, appended durably; reading, per-artwork sums, budgets.
#include "daemon/dose_ledger.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <fstream>

#include <nlohmann/json.hpp>

#include "daemon/journal.h"

namespace impasto::daemon {
namespace {

using nlohmann::json;

json OptionalJson(const std::optional<double>& v) { return v ? json(*v) : json(); }

std::string Dump(const json& j) {
  // The replace handler: a job or artwork name with invalid UTF-8 must not make a dose
  // unrecordable.
  return j.dump(-1, ' ', false, json::error_handler_t::replace) + "\n";
}

// "YYYY-MM-DDTHH:MM:SS.mmmZ" for a Unix time in ms, so "t" and "t_unix_ms" agree.
std::string FormatUtc(int64_t unix_ms) {
  const int64_t ms = ((unix_ms % 1000) + 1000) % 1000;
  const std::time_t secs = static_cast<std::time_t>((unix_ms - ms) / 1000);
  std::tm tm{};
  gmtime_r(&secs, &tm);
  char date[32];
  std::strftime(date, sizeof date, "%Y-%m-%dT%H:%M:%S", &tm);
  char millis[8];
  std::snprintf(millis, sizeof millis, ".%03dZ", static_cast<int>(ms));
  return std::string(date) + millis;
}

std::string LuxH(double lux_s) {
  char buf[96];
  std::snprintf(buf, sizeof buf, "%.3f lux·h (%.1f lux·s)", lux_s / kLuxSecondsPerLuxHour, lux_s);
  return buf;
}

bool FiniteNonNegative(double x) { return std::isfinite(x) && x >= 0.0; }

// "<what>: <strerror(errno)>" at `path`.
Error IoError(const std::string& what, const std::string& path, int err = errno) {
  return MakeError(ErrorCode::kIo, what + ": " + std::strerror(err), path);
}

// Field readers for one parsed line; errors name "path:line: field".
class LineReader {
 public:
  LineReader(const json& j, std::string where) : j_(j), where_(std::move(where)) {}

  Error Bad(const std::string& field, const std::string& what) const {
    return MakeError(ErrorCode::kParse, "dose ledger field \"" + field + "\" " + what, where_);
  }
  Status String(const char* key, std::string* out, bool required = true) const {
    if (!j_.contains(key) && !required) return OkStatus();
    if (!j_.contains(key) || !j_[key].is_string()) return Bad(key, "must be a string");
    *out = j_[key].get<std::string>();
    return OkStatus();
  }
  Status Uint(const char* key, uint64_t* out) const {
    if (!j_.contains(key) || !j_[key].is_number_unsigned()) {
      return Bad(key, "must be a non-negative integer");
    }
    *out = j_[key].get<uint64_t>();
    return OkStatus();
  }
  Status Int(const char* key, int64_t* out) const {
    if (!j_.contains(key) || !j_[key].is_number_integer()) return Bad(key, "must be an integer");
    *out = j_[key].get<int64_t>();
    return OkStatus();
  }
  Status Number(const char* key, double* out) const {
    if (!j_.contains(key) || !j_[key].is_number()) return Bad(key, "must be a number");
    *out = j_[key].get<double>();
    return OkStatus();
  }
  Status NumberOrNull(const char* key, std::optional<double>* out) const {
    if (!j_.contains(key) || j_[key].is_null()) {
      out->reset();
      return OkStatus();
    }
    if (!j_[key].is_number()) return Bad(key, "must be a number or null");
    *out = j_[key].get<double>();
    return OkStatus();
  }

 private:
  const json& j_;
  std::string where_;
};

Status ParseOn(const LineReader& r, DoseExposure* e) {
  IMPASTO_RETURN_IF_ERROR(r.Uint("id", &e->id));
  IMPASTO_RETURN_IF_ERROR(r.String("t", &e->t));
  IMPASTO_RETURN_IF_ERROR(r.Int("t_unix_ms", &e->t_unix_ms));
  IMPASTO_RETURN_IF_ERROR(r.String("job", &e->job));
  IMPASTO_RETURN_IF_ERROR(r.String("artwork", &e->artwork));
  IMPASTO_RETURN_IF_ERROR(r.String("calibration_version", &e->calibration_version, false));
  IMPASTO_RETURN_IF_ERROR(r.String("lamp", &e->lamp));
  int64_t rig_lamp = 0;
  IMPASTO_RETURN_IF_ERROR(r.Int("rig_lamp", &rig_lamp));
  e->rig_lamp = static_cast<int>(rig_lamp);
  return r.NumberOrNull("illuminance_lux", &e->illuminance_lux);
}

Status ParseOff(const LineReader& r, DoseExposure* e) {
  IMPASTO_RETURN_IF_ERROR(r.Number("on_ms", &e->on_ms));
  IMPASTO_RETURN_IF_ERROR(r.NumberOrNull("controller_on_ms", &e->controller_on_ms));
  IMPASTO_RETURN_IF_ERROR(r.NumberOrNull("lux_s", &e->lux_s));
  IMPASTO_RETURN_IF_ERROR(r.String("closed_by", &e->closed_by, false));
  e->open = false;
  return OkStatus();
}

// Parses the ledger's text.  A last line without its '\n' is torn: every record is written
// with its newline in one write(2), so a line lacking it is a write that did not complete.
Result<DoseLedgerContents> ParseLedger(const std::string& text, const std::string& path) {
  DoseLedgerContents out;
  std::map<uint64_t, size_t> index;  // id -> position in out.exposures
  size_t start = 0;
  int line_no = 0;
  while (start < text.size()) {
    const size_t nl = text.find('\n', start);
    ++line_no;
    if (nl == std::string::npos) {
      out.torn_tail = true;
      break;
    }
    const std::string line = text.substr(start, nl - start);
    start = nl + 1;
    if (line.empty()) continue;
    const std::string where = path + ":" + std::to_string(line_no);
    const json j = json::parse(line, nullptr, /*allow_exceptions=*/false);
    if (j.is_discarded() || !j.is_object()) {
      return MakeError(ErrorCode::kParse, "dose ledger line is not a JSON object", where);
    }
    if (!j.contains("record")) {
      ++out.legacy_lines;
      continue;
    }
    const LineReader r(j, where);
    const std::string record = j["record"].is_string() ? j["record"].get<std::string>() : "";
    if (record == "on") {
      DoseExposure e;
      IMPASTO_RETURN_IF_ERROR(ParseOn(r, &e));
      if (index.count(e.id)) return r.Bad("id", std::to_string(e.id) + " is used twice");
      index[e.id] = out.exposures.size();
      out.exposures.push_back(std::move(e));
    } else if (record == "off") {
      uint64_t id = 0;
      IMPASTO_RETURN_IF_ERROR(r.Uint("id", &id));
      const auto it = index.find(id);
      if (it == index.end()) {
        return r.Bad("id", std::to_string(id) + " has no \"on\" record before it");
      }
      DoseExposure& e = out.exposures[it->second];
      if (!e.open) return r.Bad("id", std::to_string(id) + " is closed twice");
      IMPASTO_RETURN_IF_ERROR(ParseOff(r, &e));
    } else {
      return r.Bad("record", "must be \"on\" or \"off\"");
    }
  }
  return out;
}

Result<std::string> ReadAll(int fd, const std::string& path) {
  std::string text;
  char buf[1 << 16];
  off_t offset = 0;
  for (;;) {
    const ssize_t n = pread(fd, buf, sizeof buf, offset);
    if (n < 0) {
      if (errno == EINTR) continue;
      return IoError("cannot read the dose ledger", path);
    }
    if (n == 0) return text;
    text.append(buf, static_cast<size_t>(n));
    offset += n;
  }
}

}  // namespace

std::optional<double> LuxSeconds(const LampExposure& e) {
  if (!e.illuminance_lux) return std::nullopt;
  // The longer of the two counts: a ledger of light damage may over-count, never under-count
  // (the controller's count can be short when its poll loop is late, the host's includes
  // command transit).
  const double ms = e.controller_on_ms ? std::max(*e.controller_on_ms, e.on_ms) : e.on_ms;
  return *e.illuminance_lux * ms / 1000.0;
}

Status AppendDose(const std::filesystem::path& ledger, const std::string& job,
                  const std::string& calibration_version,
                  const std::vector<LampExposure>& exposures) {
  std::string text;
  for (const LampExposure& e : exposures) {
    json j;
    j["t"] = UtcNow();
    j["job"] = job;
    j["calibration_version"] = calibration_version;
    j["lamp"] = e.lamp;
    j["rig_lamp"] = e.rig_lamp;
    j["on_ms"] = e.on_ms;
    j["controller_on_ms"] = OptionalJson(e.controller_on_ms);
    j["illuminance_lux"] = OptionalJson(e.illuminance_lux);
    j["lux_s"] = OptionalJson(LuxSeconds(e));
    text += Dump(j);
  }
  const int fd = open(ledger.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
  if (fd < 0) {
    return MakeError(ErrorCode::kIo, std::string("cannot open the dose ledger: ") + std::strerror(errno),
                     ledger.string());
  }
  const bool ok = write(fd, text.data(), text.size()) == static_cast<ssize_t>(text.size()) &&
                  fsync(fd) == 0;
  const int err = errno;
  close(fd);
  if (!ok) {
    return MakeError(ErrorCode::kIo, std::string("dose ledger write failed: ") + std::strerror(err),
                     ledger.string());
  }
  return OkStatus();
}

int64_t UnixMsNow() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

Result<DoseLedgerContents> ReadDoseLedger(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    Error e = IoError("cannot open the dose ledger", path.string());
    e.code = ErrorCode::kNotFound;
    return e;
  }
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) return MakeError(ErrorCode::kIo, "cannot read the dose ledger", path.string());
  return ParseLedger(text, path.string());
}

ArtworkDose SumArtworkDose(const DoseLedgerContents& contents, const std::string& artwork,
                           int64_t now_unix_ms) {
  ArtworkDose out;
  out.artwork = artwork;
  for (const DoseExposure& stored : contents.exposures) {
    if (stored.artwork != artwork) continue;
    DoseExposure e = stored;
    if (e.open) {
      // Possibly still lit: charged up to now.  A clock stepped back gives zero, not less.
      e.on_ms = static_cast<double>(std::max<int64_t>(0, now_unix_ms - e.t_unix_ms));
      e.lux_s = LuxSeconds({e.lamp, e.rig_lamp, e.on_ms, std::nullopt, e.illuminance_lux});
      ++out.open_exposures;
    }
    out.total_on_ms += e.on_ms;
    if (e.lux_s) out.total_lux_s += *e.lux_s;
    else ++out.unknown_dose_exposures;
    out.exposures.push_back(std::move(e));
  }
  return out;
}

Status CheckDoseBudget(const ArtworkDose& dose, double planned_lux_s,
                       std::optional<double> budget_lux_h) {
  if (!budget_lux_h) return OkStatus();
  const std::string name = "artwork \"" + dose.artwork + "\"";
  if (!FiniteNonNegative(planned_lux_s)) {
    return MakeError(ErrorCode::kInvalidArgument,
                     name + ": the job's planned dose is not a non-negative number of lux·s",
                     "dose budget");
  }
  if (dose.unknown_dose_exposures > 0) {
    return MakeError(ErrorCode::kInvalidArgument,
                     name + ": " + std::to_string(dose.unknown_dose_exposures) +
                         " of its exposures have no illuminance (their calibration bundle gave "
                         "none), so its dose so far is unknown and its budget of " +
                         LuxH(*budget_lux_h * kLuxSecondsPerLuxHour) +
                         " cannot be checked; a conservator must decide",
                     "dose budget");
  }
  const double budget_lux_s = *budget_lux_h * kLuxSecondsPerLuxHour;
  // Exactly reaching the budget is allowed; beyond it by any amount is not.
  if (dose.total_lux_s + planned_lux_s > budget_lux_s) {
    return MakeError(ErrorCode::kOutOfRange,
                     name + " has received " + LuxH(dose.total_lux_s) +
                         " so far; this job would add " + LuxH(planned_lux_s) +
                         ", exceeding its budget of " + LuxH(budget_lux_s),
                     "dose budget");
  }
  return OkStatus();
}

DoseLedger::~DoseLedger() {
  if (fd_ >= 0) close(fd_);
}

Status DoseLedger::Open(const std::filesystem::path& path) {
  std::lock_guard lock(mu_);
  if (fd_ >= 0) close(fd_);
  open_.clear();
  next_id_ = 1;
  repaired_torn_tail_ = false;
  path_ = path;
  fd_ = open(path.c_str(), O_RDWR | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
  if (fd_ < 0) {
    return IoError("cannot open the dose ledger", path.string());
  }
  auto fail = [this](Error e) {
    close(fd_);
    fd_ = -1;
    return e;
  };
  Result<std::string> text = ReadAll(fd_, path.string());
  if (!text.ok()) return fail(text.error());
  if (!text->empty() && text->back() != '\n') {
    // Cut the torn line so the next record does not continue it.
    const size_t nl = text->rfind('\n');
    const size_t keep = nl == std::string::npos ? 0 : nl + 1;
    if (ftruncate(fd_, static_cast<off_t>(keep)) != 0 || fsync(fd_) != 0) {
      return fail(IoError("cannot cut the dose ledger's torn last line", path.string()));
    }
    text->resize(keep);
    repaired_torn_tail_ = true;
  }
  Result<DoseLedgerContents> contents = ParseLedger(*text, path.string());
  if (!contents.ok()) return fail(contents.error());
  for (DoseExposure& e : contents->exposures) {
    next_id_ = std::max(next_id_, e.id + 1);
    if (e.open) open_[e.id] = std::move(e);
  }
  return OkStatus();
}

Status DoseLedger::AppendLocked(const std::string& line) {
  if (fd_ < 0) {
    return MakeError(ErrorCode::kInternal, "the dose ledger is not open", path_.string());
  }
  struct stat st{};
  const bool sized = fstat(fd_, &st) == 0;
  // One write of the whole line: with O_APPEND it lands whole at the end of the file.
  const ssize_t n = write(fd_, line.data(), line.size());
  if (n != static_cast<ssize_t>(line.size())) {
    const int err = n < 0 ? errno : ENOSPC;
    if (n > 0 && sized) (void)ftruncate(fd_, st.st_size);  // no half record left behind
    return IoError("dose ledger write failed", path_.string(), err);
  }
  if (fsync(fd_) != 0) {
    return IoError("dose ledger fsync failed", path_.string());
  }
  return OkStatus();
}

Result<uint64_t> DoseLedger::BeginExposure(const ExposureStart& start) {
  if (start.artwork.empty()) {
    return MakeError(ErrorCode::kInvalidArgument, "an exposure must name its artwork",
                     "job " + start.job + ", lamp " + start.lamp);
  }
  if (start.illuminance_lux && !FiniteNonNegative(*start.illuminance_lux)) {
    return MakeError(ErrorCode::kInvalidArgument, "illuminance_lux must be a non-negative number",
                     "job " + start.job + ", lamp " + start.lamp);
  }
  std::lock_guard lock(mu_);
  DoseExposure e;
  e.id = next_id_;
  e.job = start.job;
  e.artwork = start.artwork;
  e.calibration_version = start.calibration_version;
  e.lamp = start.lamp;
  e.rig_lamp = start.rig_lamp;
  e.illuminance_lux = start.illuminance_lux;
  e.t_unix_ms = UnixMsNow();
  e.t = FormatUtc(e.t_unix_ms);
  const json j = {{"record", "on"},   {"id", e.id},
                  {"t", e.t},         {"t_unix_ms", e.t_unix_ms},
                  {"job", e.job},     {"artwork", e.artwork},
                  {"calibration_version", e.calibration_version},
                  {"lamp", e.lamp},   {"rig_lamp", e.rig_lamp},
                  {"illuminance_lux", OptionalJson(e.illuminance_lux)}};
  IMPASTO_RETURN_IF_ERROR(AppendLocked(Dump(j)));
  const uint64_t id = e.id;
  ++next_id_;
  open_[id] = std::move(e);
  return id;
}

Status DoseLedger::EndExposure(uint64_t id, double on_ms, std::optional<double> controller_on_ms) {
  if (!FiniteNonNegative(on_ms) || (controller_on_ms && !FiniteNonNegative(*controller_on_ms))) {
    // Left open: the next start charges it up to then, which over-counts.
    return MakeError(ErrorCode::kInvalidArgument, "on-times must be non-negative numbers",
                     "dose exposure " + std::to_string(id));
  }
  std::lock_guard lock(mu_);
  const auto it = open_.find(id);
  if (it == open_.end()) {
    return MakeError(ErrorCode::kNotFound, "exposure " + std::to_string(id) + " is not open",
                     path_.string());
  }
  const DoseExposure& e = it->second;
  const int64_t now = UnixMsNow();
  const auto lux_s = LuxSeconds({e.lamp, e.rig_lamp, on_ms, controller_on_ms, e.illuminance_lux});
  const json j = {{"record", "off"},     {"id", id},
                  {"t", FormatUtc(now)}, {"t_unix_ms", now},
                  {"job", e.job},        {"artwork", e.artwork},
                  {"lamp", e.lamp},      {"on_ms", on_ms},
                  {"controller_on_ms", OptionalJson(controller_on_ms)},
                  {"lux_s", OptionalJson(lux_s)}};
  IMPASTO_RETURN_IF_ERROR(AppendLocked(Dump(j)));
  open_.erase(it);
  return OkStatus();
}

Result<int> DoseLedger::CloseOpenExposures(int64_t now_unix_ms, const std::string& why) {
  std::lock_guard lock(mu_);
  int closed = 0;
  while (!open_.empty()) {
    const auto it = open_.begin();
    const DoseExposure& e = it->second;
    // Charged up to when the daemon learned the lamp was off: at least as long as it was lit.
    const double on_ms = static_cast<double>(std::max<int64_t>(0, now_unix_ms - e.t_unix_ms));
    const auto lux_s = LuxSeconds({e.lamp, e.rig_lamp, on_ms, std::nullopt, e.illuminance_lux});
    const json j = {{"record", "off"},             {"id", e.id},
                    {"t", FormatUtc(now_unix_ms)}, {"t_unix_ms", now_unix_ms},
                    {"job", e.job},                {"artwork", e.artwork},
                    {"lamp", e.lamp},              {"on_ms", on_ms},
                    {"controller_on_ms", json()},  {"lux_s", OptionalJson(lux_s)},
                    {"closed_by", why}};
    IMPASTO_RETURN_IF_ERROR(AppendLocked(Dump(j)));
    open_.erase(it);
    ++closed;
  }
  return closed;
}

Result<ArtworkDose> DoseLedger::Artwork(const std::string& artwork) const {
  std::lock_guard lock(mu_);
  if (fd_ < 0) {
    return MakeError(ErrorCode::kInternal, "the dose ledger is not open", path_.string());
  }
  IMPASTO_ASSIGN_OR_RETURN(const DoseLedgerContents contents, ReadDoseLedger(path_));
  return SumArtworkDose(contents, artwork, UnixMsNow());
}

Status DoseLedger::CheckBudget(const std::string& artwork, double planned_lux_s,
                               std::optional<double> budget_lux_h) const {
  if (!budget_lux_h) return OkStatus();
  IMPASTO_ASSIGN_OR_RETURN(const ArtworkDose dose, Artwork(artwork));
  return CheckDoseBudget(dose, planned_lux_s, budget_lux_h);
}

}  // namespace impasto::daemon
