// Maps MCU ticks (32-bit, wrapping every 71.6 min at 1 MHz) to host steady-clock time.
//
// Each HEARTBEAT/CLOCK round trip gives one sample: the MCU read its clock somewhere between
// the host's send and receive times, so the midpoint is the estimate and half the round trip
// bounds its error (Cristian, "Probabilistic clock synchronization", Distrib. Comput. 3, 1989).
// Offset and rate come from a least-squares line through the recent samples whose round
// trip is near the best seen (slow trips carry queueing delay, not clock information).
#pragma once

#include <cstdint>
#include <deque>
#include <optional>

namespace impasto::rig {

class ClockSync {
 public:
  explicit ClockSync(double nominal_tick_hz = 1e6) : nominal_hz_(nominal_tick_hz) {}

  void AddSample(int64_t host_send_us, int64_t host_recv_us, uint32_t mcu_ticks);
  // Unwraps a 32-bit tick count to 64 bits, taking the value nearest the last sample.
  int64_t Extend(uint32_t ticks) const;
  // Host steady-clock microseconds at which the MCU clock read `ticks`; nullopt before the
  // first sample.
  std::optional<int64_t> ToHostUs(uint32_t ticks) const;
  // Fitted MCU tick rate's error against nominal in ppm, > 0 when the MCU counts fast (0 until
// the samples span 1 s).
  double RateErrorPpm() const;
  // Half the best round trip seen: the bound on a single sample's offset error.
  int64_t UncertaintyUs() const { return best_rtt_us_ < 0 ? -1 : best_rtt_us_ / 2; }
  size_t sample_count() const { return samples_.size(); }
  void Reset();

 private:
  struct Sample {
    double host_mid_us;
    int64_t mcu_ticks;
    int64_t rtt_us;
  };
  void Refit();

  double nominal_hz_;
  std::deque<Sample> samples_;
  int64_t last_mcu_ = 0;
  bool have_last_ = false;
  int64_t best_rtt_us_ = -1;
  // host_us = host_ref_ + (ticks - mcu_ref_) * us_per_tick_
  double host_ref_ = 0;
  int64_t mcu_ref_ = 0;
  double us_per_tick_ = 1.0;
};

}  // namespace impasto::rig
