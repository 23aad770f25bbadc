// The booth's own GPIO, wired to the host (docs/daemon.md "Door, status light, trigger"): a
// door switch (input, debounced), a status light (output) and an optional camera trigger
// (output, pulsed on request).  Lines and their polarity come from the configuration's `gpio`
// section; without one the daemon has no BoothGpio at all.
//
// One poll loop on a thread of its own samples the door every gpio.poll_ms (5 ms) and drives
// the light.  Its own thread, not the daemon's event loop, because the loop ticks every
// poll_ms (100 ms by default) while a door opening must darken the lamps within tens of ms:
// the door callback runs on this thread and posts lamps-off to the RigLink's thread directly.
// The pure parts (debouncing, the light's pattern) are free functions and a small class, so
// they are tested without threads or clocks.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "common/result.h"
#include "daemon/config.h"
#include "io/gpio_lines.h"
#include "io/modbus_panel.h"

namespace impasto::daemon {

// A level counts once it has held for debounce_ms (both edges): a contact bounce or a glitch
// shorter than that is never reported.  debounce_ms 0 follows the raw level.
class Debouncer {
 public:
  Debouncer(bool initial, int64_t debounce_ms) : stable_(initial), debounce_ms_(debounce_ms) {}
  // One sample taken at now_ms (any monotonic ms); returns the debounced level.
  bool Update(bool raw, int64_t now_ms);
  bool level() const { return stable_; }

 private:
  bool stable_;
  int64_t debounce_ms_;
  bool pending_ = false;     // raw has differed from stable_ since pending_since_ms_
  int64_t pending_since_ms_ = 0;
};

enum class LightPattern { kOff, kSteady, kSlowBlink, kFastBlink };

// idle: steady; a job (capturing, processing, paused, stopping): 1 Hz; fault or door open:
// 4 Hz.  Blinks are 50 % duty, lit for the first half of each period from t = 0.
inline constexpr int64_t kSlowBlinkPeriodMs = 1000;
inline constexpr int64_t kFastBlinkPeriodMs = 250;
LightPattern PatternFor(io::BoothState state);
bool LightOn(LightPattern pattern, int64_t t_ms);
inline bool LightOn(io::BoothState state, int64_t t_ms) { return LightOn(PatternFor(state), t_ms); }

// The lines a BoothGpio drives; any may be null (not configured).
struct BoothLines {
  std::unique_ptr<io::InputLine> door;
  std::unique_ptr<io::OutputLine> light;
  std::unique_ptr<io::OutputLine> trigger;
};

struct BoothGpioOptions {
  bool door_active_low = false;  // the door line reads low when the door is open
  bool light_active_low = false;
  bool trigger_active_low = false;
  int poll_ms = 5;
  int debounce_ms = 20;
};

class BoothGpio {
 public:
  // Called on the poll thread; must not block for long.
  struct Callbacks {
    std::function<void(bool open)> door;           // each debounced change; at Start, an open door
    std::function<void(const std::string&)> error;  // a line failed (once until it works again)
  };

  // Opens the configured lines (io::OpenInputLine / OpenOutputLine: gpiod or "fake:DIR"), the
  // outputs driven inactive.  Errors name the role and the line.
  static Result<std::unique_ptr<BoothGpio>> Open(const GpioConfig& config);
  BoothGpio(BoothLines lines, BoothGpioOptions options);
  ~BoothGpio();  // Stop()
  BoothGpio(const BoothGpio&) = delete;
  BoothGpio& operator=(const BoothGpio&) = delete;

  // Reads the door once (its level at start counts as settled; an open door is reported to
  // callbacks.door, a closed one is the assumed state and is not), then starts the poll
  // thread.
  Status Start(Callbacks callbacks);
  // Joins the poll thread and switches the light off; idempotent.
  void Stop();

  bool has_door() const { return lines_.door != nullptr; }
  // The debounced door level; false without a door line.  An unreadable door line counts
  // as open (the safe side: lamps off, nothing claimed) until it reads again.
  bool door_open() const { return door_open_.load(); }
  std::string DescribeDoor() const {
    return lines_.door ? lines_.door->Describe() : "no door line";
  }

  // The booth state the light shows (the panel's booth_state); any thread.
  void SetState(io::BoothState state) { state_.store(state); }

  bool has_trigger() const { return lines_.trigger != nullptr; }
  // Asserts the trigger line for width_us (1 us .. 1 s), then releases it.  Returns the
  // width as the host timed it, from the assert's return to the release's return, in us:
  // what the camera saw give or take one line write.  Thread-safe (one pulse at a time).
  // kNotFound without a trigger line.
  Result<int64_t> Pulse(int width_us);

 private:
  void Loop();
  void PollDoor(int64_t now_ms);
  void DriveLight(int64_t now_ms);
  // Once per line until it works again: a dead line must not flood the journal.
  void ReportError(bool* reported, const Error& e);

  BoothLines lines_;
  BoothGpioOptions options_;
  Callbacks callbacks_;
  Debouncer door_;
  std::atomic<bool> door_open_{false};
  std::atomic<io::BoothState> state_{io::BoothState::kIdle};
  int light_on_ = -1;  // the light as last driven: 1 lit, 0 dark, -1 not yet (poll thread)
  bool door_error_reported_ = false, light_error_reported_ = false;
  int64_t t0_ms_ = 0;
  std::mutex trigger_mu_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace impasto::daemon
