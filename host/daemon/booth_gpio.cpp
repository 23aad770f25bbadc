// BoothGpio: the door, the status light and the trigger line (booth_gpio.h).
#include "daemon/booth_gpio.h"

#include <chrono>

namespace impasto::daemon {
namespace {

int64_t NowMs() { return io::MonotonicUs() / 1000; }

std::string LineName(const char* role, const GpioLine& l) {
  return std::string("gpio.") + role + " (" + l.chip + " line " + std::to_string(l.line) + ")";
}

// The line's error with the configuration's name for it in front, so a bad offset says
// which key to fix.
Error Named(Error e, const char* role, const GpioLine& l) {
  e.message = LineName(role, l) + ": " + e.message;
  return e;
}

}  // namespace

bool Debouncer::Update(bool raw, int64_t now_ms) {
  if (raw == stable_) {
    pending_ = false;  // a glitch that ended before debounce_ms: forgotten
    return stable_;
  }
  if (!pending_) {
    pending_ = true;
    pending_since_ms_ = now_ms;
  }
  if (now_ms - pending_since_ms_ >= debounce_ms_) {
    stable_ = raw;
    pending_ = false;
  }
  return stable_;
}

LightPattern PatternFor(io::BoothState state) {
  switch (state) {
    case io::BoothState::kIdle:
      return LightPattern::kSteady;
    case io::BoothState::kCapturing:
    case io::BoothState::kProcessing:
    case io::BoothState::kPaused:
    case io::BoothState::kStopping:
      return LightPattern::kSlowBlink;
    case io::BoothState::kFault:
    case io::BoothState::kDoorOpen:
      return LightPattern::kFastBlink;
  }
  return LightPattern::kFastBlink;  // an unknown state is shown as something to look at
}

bool LightOn(LightPattern pattern, int64_t t_ms) {
  auto blink = [t_ms](int64_t period_ms) {
    const int64_t phase = ((t_ms % period_ms) + period_ms) % period_ms;  // t < 0 too
    return phase < period_ms / 2;
  };
  switch (pattern) {
    case LightPattern::kOff:
      return false;
    case LightPattern::kSteady:
      return true;
    case LightPattern::kSlowBlink:
      return blink(kSlowBlinkPeriodMs);
    case LightPattern::kFastBlink:
      return blink(kFastBlinkPeriodMs);
  }
  return false;
}

Result<std::unique_ptr<BoothGpio>> BoothGpio::Open(const GpioConfig& config) {
  BoothLines lines;
  BoothGpioOptions o;
  o.poll_ms = config.poll_ms;
  o.debounce_ms = config.door_debounce_ms;
  if (config.door) {
    auto in = io::OpenInputLine(config.door->chip, config.door->line);
    if (!in.ok()) return Named(in.error(), "door", *config.door);
    lines.door = std::move(in).value();
    o.door_active_low = config.door->active_low;
  }
  // Outputs start inactive: the light is driven by the poll thread once it runs, and a
  // trigger must never be asserted by opening it.
  if (config.light) {
    auto out = io::OpenOutputLine(config.light->chip, config.light->line, config.light->active_low);
    if (!out.ok()) return Named(out.error(), "light", *config.light);
    lines.light = std::move(out).value();
    o.light_active_low = config.light->active_low;
  }
  if (config.trigger) {
    auto out = io::OpenOutputLine(config.trigger->chip, config.trigger->line,
                                  config.trigger->active_low);
    if (!out.ok()) return Named(out.error(), "trigger", *config.trigger);
    lines.trigger = std::move(out).value();
    o.trigger_active_low = config.trigger->active_low;
  }
  return std::make_unique<BoothGpio>(std::move(lines), o);
}

BoothGpio::BoothGpio(BoothLines lines, BoothGpioOptions options)
    : lines_(std::move(lines)), options_(options), door_(false, options.debounce_ms) {}

BoothGpio::~BoothGpio() { Stop(); }

Status BoothGpio::Start(Callbacks callbacks) {
  callbacks_ = std::move(callbacks);
  t0_ms_ = NowMs();
  if (lines_.door) {
    auto raw = lines_.door->Get();
    if (!raw.ok()) return raw.error();
    const bool open = *raw != options_.door_active_low;
    door_ = Debouncer(open, options_.debounce_ms);
    door_open_ = open;
    if (open && callbacks_.door) callbacks_.door(true);
  }
  DriveLight(t0_ms_);
  thread_ = std::thread([this] { Loop(); });
  return OkStatus();
}

void BoothGpio::Stop() {
  stop_ = true;
  if (thread_.joinable()) thread_.join();
  if (lines_.light && light_on_ != 0) {
    // The light off says "no daemon": a booth whose light is dark is not being watched.
    if (lines_.light->Set(options_.light_active_low).ok()) light_on_ = 0;
  }
}

void BoothGpio::Loop() {
  const auto period = std::chrono::milliseconds(options_.poll_ms);
  auto next = std::chrono::steady_clock::now();
  while (!stop_.load()) {
    const int64_t now = NowMs();
    PollDoor(now);
    DriveLight(now);
    next += period;
    const auto now_tp = std::chrono::steady_clock::now();
    if (next < now_tp) next = now_tp;  // fell behind (a loaded machine): no burst to catch up
    std::this_thread::sleep_until(next);
  }
}

void BoothGpio::PollDoor(int64_t now_ms) {
  if (!lines_.door) return;
  auto raw = lines_.door->Get();
  bool open_raw = true;  // unreadable counts as open: the safe side
  if (raw.ok()) {
    open_raw = *raw != options_.door_active_low;
    door_error_reported_ = false;
  } else {
    ReportError(&door_error_reported_, raw.error());
  }
  const bool was = door_.level();
  const bool now = door_.Update(open_raw, now_ms);
  if (now == was) return;
  door_open_ = now;
  if (callbacks_.door) callbacks_.door(now);
}

void BoothGpio::DriveLight(int64_t now_ms) {
  if (!lines_.light) return;
  const int on = LightOn(state_.load(), now_ms - t0_ms_) ? 1 : 0;
  if (on == light_on_) return;
  const Status s = lines_.light->Set((on == 1) != options_.light_active_low);
  if (s.ok()) {
    light_on_ = on;
    light_error_reported_ = false;
  } else {
    ReportError(&light_error_reported_, s.error());  // retried on the next poll
  }
}

void BoothGpio::ReportError(bool* reported, const Error& e) {
  if (*reported) return;
  *reported = true;
  if (callbacks_.error) callbacks_.error(e.ToString());
}

Result<int64_t> BoothGpio::Pulse(int width_us) {
  if (!lines_.trigger) {
    return MakeError(ErrorCode::kNotFound, "no trigger line is configured", "gpio.trigger");
  }
  if (width_us < 1 || width_us > 1000000) {
    return MakeError(ErrorCode::kOutOfRange,
                     "pulse width " + std::to_string(width_us) + " us is outside 1 us .. 1 s",
                     lines_.trigger->Describe());
  }
  std::lock_guard<std::mutex> lock(trigger_mu_);
  const bool active = !options_.trigger_active_low;
  IMPASTO_RETURN_IF_ERROR(lines_.trigger->Set(active));
  const int64_t t_on = io::MonotonicUs();
  const int64_t t_end = t_on + width_us;
  // Sleep most of it, spin the last 200 us: a sleep alone overshoots by the scheduler's
  // wake-up latency (50-100 us idle, milliseconds on a loaded machine).
  if (width_us > 400) std::this_thread::sleep_for(std::chrono::microseconds(width_us - 200));
  while (io::MonotonicUs() < t_end) {
  }
  const Status off = lines_.trigger->Set(!active);
  const int64_t t_off = io::MonotonicUs();
  if (!off.ok()) {
    // A trigger stuck asserted would keep a camera exposing: try once more before failing.
    if (!lines_.trigger->Set(!active).ok()) return off.error();
  }
  return t_off - t_on;
}

}  // namespace impasto::daemon
