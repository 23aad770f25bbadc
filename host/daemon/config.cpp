// Config parsing: every key is checked for type and range and named in its error.
#include "daemon/config.h"

#include <cmath>
#include <fstream>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>

#include "io/ip_network.h"

namespace impasto::daemon {
namespace {

using nlohmann::json;

class KeyReader {
 public:
  KeyReader(const json& obj, std::string where) : obj_(obj), where_(std::move(where)) {}

  Status CheckKnown(const std::set<std::string>& known) const {
    for (auto it = obj_.begin(); it != obj_.end(); ++it) {
      if (!known.count(it.key())) {
        return MakeError(ErrorCode::kInvalidArgument, "unknown key \"" + it.key() + "\"",
                         Field(it.key()));
      }
    }
    return OkStatus();
  }
  std::string Field(const std::string& key) const { return where_ + ": " + key; }
  bool Has(const std::string& key) const { return obj_.contains(key); }

  Status String(const std::string& key, bool required, std::string* out) const {
    if (!obj_.contains(key)) return Missing(key, required);
    const json& v = obj_[key];
    if (!v.is_string() || v.get<std::string>().empty()) {
      return MakeError(ErrorCode::kInvalidArgument, "must be a non-empty string", Field(key));
    }
    *out = v.get<std::string>();
    return OkStatus();
  }
  Status Int(const std::string& key, int lo, int hi, int* out) const {
    if (!obj_.contains(key)) return OkStatus();
    const json& v = obj_[key];
    if (!v.is_number_integer()) {
      return MakeError(ErrorCode::kInvalidArgument, "must be an integer", Field(key));
    }
    const int64_t x = v.get<int64_t>();
    if (x < lo || x > hi) {
      return MakeError(ErrorCode::kOutOfRange,
                       std::to_string(x) + " is outside [" + std::to_string(lo) + ", " +
                           std::to_string(hi) + "]",
                       Field(key));
    }
    *out = static_cast<int>(x);
    return OkStatus();
  }
  Status Fraction(const std::string& key, double* out) const {
    if (!obj_.contains(key)) return OkStatus();
    const json& v = obj_[key];
    if (!v.is_number()) return MakeError(ErrorCode::kInvalidArgument, "must be a number", Field(key));
    const double x = v.get<double>();
    if (!(x >= 0.0 && x <= 1.0)) {
      return MakeError(ErrorCode::kOutOfRange, "must be a fraction in [0, 1]", Field(key));
    }
    *out = x;
    return OkStatus();
  }
  // A number above `lo` (or at it, when lo_inclusive).  Absent leaves *out alone.
  Status Number(const std::string& key, double lo, bool lo_inclusive, double* out) const {
    if (!obj_.contains(key)) return OkStatus();
    const json& v = obj_[key];
    if (!v.is_number()) {
      return MakeError(ErrorCode::kInvalidArgument, "must be a number", Field(key));
    }
    const double x = v.get<double>();
    if (!(lo_inclusive ? x >= lo : x > lo) || !std::isfinite(x)) {
      return MakeError(ErrorCode::kOutOfRange,
                       std::string("must be a number ") + (lo_inclusive ? ">= " : "> ") + Num(lo),
                       Field(key));
    }
    *out = x;
    return OkStatus();
  }
  Status Bool(const std::string& key, bool* out) const {
    if (!obj_.contains(key)) return OkStatus();
    if (!obj_[key].is_boolean()) {
      return MakeError(ErrorCode::kInvalidArgument, "must be true or false", Field(key));
    }
    *out = obj_[key].get<bool>();
    return OkStatus();
  }

 private:
  static std::string Num(double x) {
    std::ostringstream os;
    os << x;
    return os.str();
  }
  Status Missing(const std::string& key, bool required) const {
    if (!required) return OkStatus();
    return MakeError(ErrorCode::kNotFound, "required key is missing", Field(key));
  }
  const json& obj_;
  std::string where_;
};

// Lamp on-times: the firmware switches a lamp off after 20 s on (firmware/README.md), so a
// settle plus exposure beyond that could never complete.
constexpr int kMaxLampMs = 19000;

Status ReadTiming(const json& obj, const std::string& where, LampTiming* t) {
  if (!obj.is_object()) return MakeError(ErrorCode::kInvalidArgument, "must be an object", where);
  KeyReader r(obj, where);
  IMPASTO_RETURN_IF_ERROR(r.CheckKnown({"settle_ms", "exposure_ms"}));
  IMPASTO_RETURN_IF_ERROR(r.Int("settle_ms", 0, kMaxLampMs, &t->settle_ms));
  IMPASTO_RETURN_IF_ERROR(r.Int("exposure_ms", 0, kMaxLampMs, &t->exposure_ms));
  if (t->settle_ms + t->exposure_ms > kMaxLampMs) {
    return MakeError(ErrorCode::kOutOfRange,
                     "settle_ms + exposure_ms exceeds the controller's 20 s lamp limit", where);
  }
  return OkStatus();
}

// dose_budget: {"default_lux_h": B, "artworks": {"ID": B, ...}}, every B > 0 lux·h.
Status ReadBudgets(const json& obj, const std::string& where, DaemonConfig* c) {
  if (!obj.is_object()) return MakeError(ErrorCode::kInvalidArgument, "must be an object", where);
  KeyReader r(obj, where);
  IMPASTO_RETURN_IF_ERROR(r.CheckKnown({"default_lux_h", "artworks"}));
  if (r.Has("default_lux_h")) {
    double b = 0.0;
    IMPASTO_RETURN_IF_ERROR(r.Number("default_lux_h", 0.0, false, &b));
    c->default_budget_lux_h = b;
  }
  if (!r.Has("artworks")) return OkStatus();
  const json& a = obj["artworks"];
  const std::string aw = r.Field("artworks");
  if (!a.is_object()) return MakeError(ErrorCode::kInvalidArgument, "must be an object", aw);
  for (auto it = a.begin(); it != a.end(); ++it) {
    const std::string key = aw + "." + it.key();
    if (it.key().empty()) {
      return MakeError(ErrorCode::kInvalidArgument, "artwork id must not be empty", key);
    }
    if (!it.value().is_number()) {
      return MakeError(ErrorCode::kInvalidArgument, "must be a number of lux·h", key);
    }
    const double b = it.value().get<double>();
    if (!(b > 0.0) || !std::isfinite(b)) {
      return MakeError(ErrorCode::kOutOfRange, "must be a number of lux·h > 0", key);
    }
    c->artwork_budget_lux_h[it.key()] = b;
  }
  return OkStatus();
}

// modbus.address must be an IP literal the server can bind; modbus.allow_write a list of IP
// or CIDR strings, each checked as the panel will read it (io/ip_network.h).
Status ReadModbus(const json& m, const KeyReader& mr, DaemonConfig* c) {
  IMPASTO_RETURN_IF_ERROR(mr.String("address", false, &c->modbus_address));
  if (const auto a = io::ParseIpAddress(c->modbus_address); !a.ok()) {
    return MakeError(ErrorCode::kInvalidArgument, a.error().message, mr.Field("address"));
  }
  IMPASTO_RETURN_IF_ERROR(mr.Int("port", 0, 65535, &c->modbus_port));
  if (m.contains("allow_write")) {
    const json& list = m["allow_write"];
    const std::string where = mr.Field("allow_write");
    if (!list.is_array()) {
      return MakeError(ErrorCode::kInvalidArgument,
                       "must be an array of IP addresses or CIDR networks, e.g. [\"127.0.0.1/32\"]",
                       where);
    }
    c->modbus_allow_write.clear();
    for (size_t i = 0; i < list.size(); ++i) {
      const std::string item = where + "[" + std::to_string(i) + "]";
      if (!list[i].is_string()) return MakeError(ErrorCode::kInvalidArgument, "must be a string", item);
      const std::string text = list[i].get<std::string>();
      if (const auto n = io::ParseIpNetwork(text); !n.ok()) {
        return MakeError(ErrorCode::kInvalidArgument, n.error().message, item);
      }
      c->modbus_allow_write.push_back(text);
    }
  }
  // 256 connections is far more panels than a booth has; the limit bounds file descriptors.
  IMPASTO_RETURN_IF_ERROR(mr.Int("max_connections", 1, 256, &c->modbus_max_connections));
  IMPASTO_RETURN_IF_ERROR(mr.Int("idle_timeout_s", 1, 86400, &c->modbus_idle_timeout_s));
  return OkStatus();
}

std::filesystem::path Resolve(const std::filesystem::path& base, const std::string& p) {
  const std::filesystem::path path(p);
  return path.is_absolute() || base.empty() ? path : base / path;
}

// ---- gpio: {"chip", "poll_ms", "door": {"line", "active_low", "debounce_ms",
// "open_limit_s"}, "light": {"line", "active_low"}, "trigger": {"line", "active_low"}}.
// Each line may name its own "chip".  "fake:DIR" chips resolve DIR like other paths.
std::string ResolveChip(const std::filesystem::path& base, const std::string& chip) {
  if (chip.rfind("fake:", 0) != 0) return chip;
  return "fake:" + Resolve(base, chip.substr(5)).string();
}

Status ReadGpioLine(const json& obj, const std::string& where, const std::set<std::string>& extra,
                    const std::string& chip, const std::filesystem::path& base, GpioLine* out) {
  if (!obj.is_object()) return MakeError(ErrorCode::kInvalidArgument, "must be an object", where);
  KeyReader r(obj, where);
  std::set<std::string> known = {"chip", "line", "active_low"};
  known.insert(extra.begin(), extra.end());
  IMPASTO_RETURN_IF_ERROR(r.CheckKnown(known));
  out->chip = chip;
  IMPASTO_RETURN_IF_ERROR(r.String("chip", false, &out->chip));
  if (out->chip.empty()) {
    return MakeError(ErrorCode::kNotFound, "no chip: set gpio.chip or this line's chip",
                     r.Field("chip"));
  }
  out->chip = ResolveChip(base, out->chip);
  if (!r.Has("line")) {
    return MakeError(ErrorCode::kNotFound, "required key is missing", r.Field("line"));
  }
  int line = 0;
  // libgpiod 1.6 offsets are unsigned; no booth chip has anywhere near 4096 lines.
  IMPASTO_RETURN_IF_ERROR(r.Int("line", 0, 4095, &line));
  out->line = static_cast<unsigned>(line);
  IMPASTO_RETURN_IF_ERROR(r.Bool("active_low", &out->active_low));
  return OkStatus();
}

Status ReadGpio(const json& g, const std::string& where, const std::filesystem::path& base,
                GpioConfig* c) {
  if (!g.is_object()) return MakeError(ErrorCode::kInvalidArgument, "must be an object", where);
  KeyReader r(g, where);
  IMPASTO_RETURN_IF_ERROR(r.CheckKnown({"chip", "poll_ms", "door", "light", "trigger"}));
  IMPASTO_RETURN_IF_ERROR(r.String("chip", false, &c->chip));
  c->chip = ResolveChip(base, c->chip);
  // 1..50 ms: the door's debounce and the 4 Hz blink need a few samples per period.
  IMPASTO_RETURN_IF_ERROR(r.Int("poll_ms", 1, 50, &c->poll_ms));
  if (r.Has("door")) {
    GpioLine l;
    IMPASTO_RETURN_IF_ERROR(ReadGpioLine(g["door"], where + ".door",
                                         {"debounce_ms", "open_limit_s"}, c->chip, base, &l));
    KeyReader dr(g["door"], where + ".door");
    IMPASTO_RETURN_IF_ERROR(dr.Int("debounce_ms", 0, 1000, &c->door_debounce_ms));
    IMPASTO_RETURN_IF_ERROR(dr.Int("open_limit_s", 1, 86400, &c->door_open_limit_s));
    c->door = l;
  }
  for (const char* name : {"light", "trigger"}) {
    if (!r.Has(name)) continue;
    GpioLine l;
    IMPASTO_RETURN_IF_ERROR(ReadGpioLine(g[name], where + "." + name, {}, c->chip, base, &l));
    (std::string(name) == "light" ? c->light : c->trigger) = l;
  }
  if (!c->door && !c->light && !c->trigger) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "names no line: give door, light or trigger (or drop gpio)", where);
  }
  // Two roles on one line would fight over it (and gpiod refuses the second request).
  const std::vector<std::pair<std::string, const std::optional<GpioLine>*>> roles = {
      {"door", &c->door}, {"light", &c->light}, {"trigger", &c->trigger}};
  for (size_t i = 0; i < roles.size(); ++i) {
    for (size_t j = i + 1; j < roles.size(); ++j) {
      const auto& a = *roles[i].second;
      const auto& b = *roles[j].second;
      if (a && b && a->chip == b->chip && a->line == b->line) {
        return MakeError(ErrorCode::kInvalidArgument,
                         roles[i].first + " and " + roles[j].first + " are both line " +
                             std::to_string(a->line) + " of " + a->chip,
                         where + "." + roles[j].first);
      }
    }
  }
  return OkStatus();
}

// ---- Hardware-timed steps: "camera_trigger": "none"|"controller", "trigger_pulse_us",
// "xsync_timeout_ms", "lamp_current_ma": {"default"|LAMP: {"min", "max"}}.
Status ReadBand(const json& obj, const std::string& where, CurrentBand* b) {
  if (!obj.is_object()) return MakeError(ErrorCode::kInvalidArgument, "must be an object", where);
  KeyReader r(obj, where);
  IMPASTO_RETURN_IF_ERROR(r.CheckKnown({"min", "max"}));
  IMPASTO_RETURN_IF_ERROR(r.Int("min", 0, 65535, &b->min_ma));  // STEP_DONE's u16 field
  IMPASTO_RETURN_IF_ERROR(r.Int("max", 0, 65535, &b->max_ma));
  if (b->min_ma > b->max_ma) {
    return MakeError(ErrorCode::kOutOfRange,
                     "min " + std::to_string(b->min_ma) + " mA is above max " + std::to_string(b->max_ma) + " mA",
                     where);
  }
  return OkStatus();
}

Status ReadTriggerKeys(const json& doc, const KeyReader& r, DaemonConfig* c) {
  std::string trigger = "none";
  IMPASTO_RETURN_IF_ERROR(r.String("camera_trigger", false, &trigger));
  if (trigger != "none" && trigger != "controller") {
    return MakeError(ErrorCode::kInvalidArgument, "\"" + trigger + "\" is not \"none\" or \"controller\"",
                     r.Field("camera_trigger"));
  }
  c->camera_trigger = trigger == "controller" ? CameraTrigger::kController : CameraTrigger::kNone;
  // The firmware's own step limits (protocol/messages.h), so a bad value stops the daemon at
  // start, not the first job at LOAD_STEP.
  IMPASTO_RETURN_IF_ERROR(r.Int("trigger_pulse_us", 1, 1000000, &c->trigger_pulse_us));
  IMPASTO_RETURN_IF_ERROR(r.Int("xsync_timeout_ms", 1, 30000, &c->xsync_timeout_ms));
  if (r.Has("lamp_current_ma")) {
    const json& l = doc["lamp_current_ma"];
    const std::string lw = r.Field("lamp_current_ma");
    if (!l.is_object()) return MakeError(ErrorCode::kInvalidArgument, "must be an object", lw);
    if (l.contains("default")) IMPASTO_RETURN_IF_ERROR(ReadBand(l["default"], lw + ".default", &c->default_current));
    for (auto it = l.begin(); it != l.end(); ++it) {
      if (it.key() == "default") continue;
      CurrentBand b = c->default_current;  // a lamp's entry overrides only what it names
      IMPASTO_RETURN_IF_ERROR(ReadBand(it.value(), lw + "." + it.key(), &b));
      c->lamp_current[it.key()] = b;
    }
  }
  if (c->camera_trigger != CameraTrigger::kController) return OkStatus();
  // The controller refuses a step whose settle exceeds 10 s or whose settle plus X-sync window
  // reaches a lamp's 20 s on-time limit (sequencer.c): say so for the lamp entry at fault.
  std::vector<std::pair<std::string, LampTiming>> timings = {{"lamps.default", c->default_timing}};
  for (const auto& [name, t] : c->lamp_timing) timings.push_back({"lamps." + name, t});
  for (const auto& [key, t] : timings) {
    if (t.settle_ms > 10000 || t.settle_ms + c->xsync_timeout_ms >= 20000) {
      return MakeError(ErrorCode::kOutOfRange,
                       "with camera_trigger \"controller\" settle_ms must be at most 10000 and settle_ms + "
                       "xsync_timeout_ms under 20000 (the controller's step limits)",
                       r.Field(key));
    }
  }
  return OkStatus();
}

}  // namespace

Status ValidateCameraSpec(const std::string& spec, const std::string& where) {
  const auto colon = spec.find(':');
  const std::string kind = colon == std::string::npos ? spec : spec.substr(0, colon);
  const std::string arg = colon == std::string::npos ? "" : spec.substr(colon + 1);
  if ((kind != "sim" && kind != "v4l2" && kind != "libcamera") || arg.empty()) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "\"" + spec + "\" is not sim:STACK_DIR, v4l2:/dev/videoN or libcamera:ID",
                     where);
  }
  return OkStatus();
}

Result<DaemonConfig> ParseConfig(const std::string& json_text, const std::string& where,
                                 const std::filesystem::path& base_dir) {
  const json doc = json::parse(json_text, nullptr, /*allow_exceptions=*/false);
  if (doc.is_discarded()) return MakeError(ErrorCode::kParse, "not valid JSON", where);
  if (!doc.is_object()) return MakeError(ErrorCode::kParse, "must be a JSON object", where);
  KeyReader r(doc, where);
  IMPASTO_RETURN_IF_ERROR(r.CheckKnown(
      {"rig", "camera", "calibration", "spool", "output", "modbus", "lamps", "heartbeat_ms",
       "poll_ms", "auto_run", "frame_timeout_ms", "rig_max_attempts", "max_saturated_fraction",
       "min_signal_fraction", "max_dark_fraction", "estimator_threads", "preview_illuminant",
       "dose_budget", "fault_latch_after", "min_free_mb", "frame_retries", "gpio",
       "camera_trigger", "trigger_pulse_us", "xsync_timeout_ms", "lamp_current_ma"}));
  DaemonConfig c;
  std::string s;
  IMPASTO_RETURN_IF_ERROR(r.String("rig", true, &c.rig));
  IMPASTO_RETURN_IF_ERROR(r.String("camera", true, &c.camera));
  IMPASTO_RETURN_IF_ERROR(ValidateCameraSpec(c.camera, r.Field("camera")));
  if (c.camera.rfind("sim:", 0) == 0) {
    c.camera = "sim:" + Resolve(base_dir, c.camera.substr(4)).string();
  }
  IMPASTO_RETURN_IF_ERROR(r.String("calibration", true, &s));
  c.calibration = Resolve(base_dir, s);
  IMPASTO_RETURN_IF_ERROR(r.String("spool", true, &s));
  c.spool = Resolve(base_dir, s);
  IMPASTO_RETURN_IF_ERROR(r.String("output", true, &s));
  c.output = Resolve(base_dir, s);
  if (r.Has("modbus")) {
    const json& m = doc["modbus"];
    const std::string mw = r.Field("modbus");
    if (!m.is_object()) return MakeError(ErrorCode::kInvalidArgument, "must be an object", mw);
    KeyReader mr(m, mw);
    IMPASTO_RETURN_IF_ERROR(mr.CheckKnown(
        {"address", "port", "allow_write", "max_connections", "idle_timeout_s"}));
    IMPASTO_RETURN_IF_ERROR(ReadModbus(m, mr, &c));
  }
  if (r.Has("lamps")) {
    const json& l = doc["lamps"];
    const std::string lw = r.Field("lamps");
    if (!l.is_object()) return MakeError(ErrorCode::kInvalidArgument, "must be an object", lw);
    for (auto it = l.begin(); it != l.end(); ++it) {
      if (it.key() == "default") {
        IMPASTO_RETURN_IF_ERROR(ReadTiming(it.value(), lw + ".default", &c.default_timing));
      }
    }
    for (auto it = l.begin(); it != l.end(); ++it) {
      if (it.key() == "default") continue;
      LampTiming t = c.default_timing;  // a lamp's entry overrides only what it names
      IMPASTO_RETURN_IF_ERROR(ReadTiming(it.value(), lw + "." + it.key(), &t));
      c.lamp_timing[it.key()] = t;
    }
  }
  // 250 ms is the firmware's period; it shuts lamps down after 4 missed periods, so a longer
  // period than 250 ms would trip it.
  IMPASTO_RETURN_IF_ERROR(r.Int("heartbeat_ms", 20, 250, &c.heartbeat_ms));
  IMPASTO_RETURN_IF_ERROR(r.Int("poll_ms", 10, 1000, &c.poll_ms));
  IMPASTO_RETURN_IF_ERROR(r.Bool("auto_run", &c.auto_run));
  IMPASTO_RETURN_IF_ERROR(r.Int("frame_timeout_ms", 10, 60000, &c.frame_timeout_ms));
  IMPASTO_RETURN_IF_ERROR(r.Int("rig_max_attempts", 1, 16, &c.rig_max_attempts));
  IMPASTO_RETURN_IF_ERROR(r.Fraction("max_saturated_fraction", &c.max_saturated_fraction));
  IMPASTO_RETURN_IF_ERROR(r.Fraction("min_signal_fraction", &c.min_signal_fraction));
  IMPASTO_RETURN_IF_ERROR(r.Fraction("max_dark_fraction", &c.max_dark_fraction));
  IMPASTO_RETURN_IF_ERROR(r.Int("estimator_threads", 0, 256, &c.estimator_threads));
  IMPASTO_RETURN_IF_ERROR(r.String("preview_illuminant", false, &c.preview_illuminant));
  if (r.Has("dose_budget")) {
    IMPASTO_RETURN_IF_ERROR(ReadBudgets(doc["dose_budget"], r.Field("dose_budget"), &c));
  }
  IMPASTO_RETURN_IF_ERROR(r.Int("fault_latch_after", 1, 1000, &c.fault_latch_after));
  IMPASTO_RETURN_IF_ERROR(r.Number("min_free_mb", 0.0, true, &c.min_free_mb));
  // More than a few retakes means the controller keeps interrupting: a fault, not bad luck.
  IMPASTO_RETURN_IF_ERROR(r.Int("frame_retries", 0, 5, &c.frame_retries));
  if (r.Has("gpio")) {
    GpioConfig g;
    IMPASTO_RETURN_IF_ERROR(ReadGpio(doc["gpio"], r.Field("gpio"), base_dir, &g));
    c.gpio = g;
  }
  IMPASTO_RETURN_IF_ERROR(ReadTriggerKeys(doc, r, &c));
  return c;
}

Result<DaemonConfig> LoadConfig(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return MakeError(ErrorCode::kNotFound, "cannot open the configuration", path.string());
  std::stringstream ss;
  ss << in.rdbuf();
  IMPASTO_ASSIGN_OR_RETURN(DaemonConfig c,
                           ParseConfig(ss.str(), path.string(), path.parent_path()));
  c.source = path;
  return c;
}

std::optional<double> DaemonConfig::BudgetLuxH(const std::string& artwork) const {
  const auto it = artwork_budget_lux_h.find(artwork);
  if (it != artwork_budget_lux_h.end()) return it->second;
  return default_budget_lux_h;
}

LampTiming TimingFor(const DaemonConfig& config, const std::string& lamp_name) {
  const auto it = config.lamp_timing.find(lamp_name);
  return it == config.lamp_timing.end() ? config.default_timing : it->second;
}

CurrentBand CurrentBandFor(const DaemonConfig& config, const std::string& lamp_name) {
  const auto it = config.lamp_current.find(lamp_name);
  return it == config.lamp_current.end() ? config.default_current : it->second;
}

}  // namespace impasto::daemon
