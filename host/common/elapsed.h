// Wall time for stage timings and reports: a monotonic clock (steady_clock, never stepped by
// NTP), so a stage's duration is never negative or inflated by a clock change mid-job.
#pragma once

#include <chrono>

namespace impasto {

using SteadyClock = std::chrono::steady_clock;

// Milliseconds elapsed since `t0`, as a double (sub-millisecond stages stay visible).
inline double MsSince(SteadyClock::time_point t0) {
  return std::chrono::duration<double, std::milli>(SteadyClock::now() - t0).count();
}

}  // namespace impasto
