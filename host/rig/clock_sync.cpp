#include "rig/clock_sync.h"

#include <algorithm>
#include <cmath>

namespace impasto::rig {
namespace {
constexpr size_t kMaxSamples = 32;          // 8 s of heartbeats at 250 ms
constexpr double kMinSpanTicks = 1e6;       // fit a rate only over >= 1 s of MCU time
// A crystal is within 100 ppm, the STM32's HSI fallback within 1 % (DS8626 table 33), an
// emulator's time within about 10 %; beyond 20 % the samples are wrong, not the clock.
constexpr double kMaxRateError = 0.2;
}  // namespace

void ClockSync::Reset() {
  samples_.clear();
  have_last_ = false;
  best_rtt_us_ = -1;
}

int64_t ClockSync::Extend(uint32_t ticks) const {
  if (!have_last_) return ticks;
  int32_t delta = static_cast<int32_t>(ticks - static_cast<uint32_t>(last_mcu_));
  return last_mcu_ + delta;
}

void ClockSync::AddSample(int64_t host_send_us, int64_t host_recv_us, uint32_t mcu_ticks) {
  int64_t rtt = std::max<int64_t>(0, host_recv_us - host_send_us);
  int64_t mcu = Extend(mcu_ticks);
  if (have_last_ && mcu < last_mcu_) return;  // out of order: ignore
  last_mcu_ = mcu;
  have_last_ = true;
  if (best_rtt_us_ < 0 || rtt < best_rtt_us_) best_rtt_us_ = rtt;
  samples_.push_back({0.5 * static_cast<double>(host_send_us + host_recv_us), mcu, rtt});
  if (samples_.size() > kMaxSamples) samples_.pop_front();
  Refit();
}

void ClockSync::Refit() {
  int64_t best = samples_.front().rtt_us;
  for (const auto& s : samples_) best = std::min(best, s.rtt_us);
  // Keep samples within 2x (plus 1 ms of scheduling jitter) of the best trip in the window.
  const int64_t limit = 2 * best + 1000;
  double n = 0, sx = 0, sy = 0;
  int64_t x0 = samples_.back().mcu_ticks;
  for (const auto& s : samples_) {
    if (s.rtt_us > limit) continue;
    n += 1;
    sx += static_cast<double>(s.mcu_ticks - x0);
    sy += s.host_mid_us;
  }
  double mx = sx / n, my = sy / n;
  double sxx = 0, sxy = 0, min_x = 0, max_x = 0;
  for (const auto& s : samples_) {
    if (s.rtt_us > limit) continue;
    double dx = static_cast<double>(s.mcu_ticks - x0) - mx;
    sxx += dx * dx;
    sxy += dx * (s.host_mid_us - my);
    min_x = std::min(min_x, static_cast<double>(s.mcu_ticks - x0));
    max_x = std::max(max_x, static_cast<double>(s.mcu_ticks - x0));
  }
  double nominal = 1e6 / nominal_hz_;
  us_per_tick_ = nominal;
  if (max_x - min_x >= kMinSpanTicks && sxx > 0) {
    double slope = sxy / sxx;
    if (std::isfinite(slope) && std::abs(slope / nominal - 1.0) < kMaxRateError) {
      us_per_tick_ = slope;
    }
  }
  mcu_ref_ = x0;
  host_ref_ = my - mx * us_per_tick_;
}

std::optional<int64_t> ClockSync::ToHostUs(uint32_t ticks) const {
  if (samples_.empty()) return std::nullopt;
  double dt = static_cast<double>(Extend(ticks) - mcu_ref_);
  return static_cast<int64_t>(std::llround(host_ref_ + dt * us_per_tick_));
}

double ClockSync::RateErrorPpm() const {
  double nominal = 1e6 / nominal_hz_;
  return (nominal / us_per_tick_ - 1.0) * 1e6;  // > 0: the MCU counts fast
}

}  // namespace impasto::rig
