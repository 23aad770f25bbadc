// Random numbers for the simulator that do not depend on threading: every (seed, stream,
// row) triple seeds its own small generator, so rows can be simulated in any order on any
// number of threads and the bytes come out the same (issue item 1: "one seed -> identical
// bytes").
#pragma once

#include <cstdint>

namespace impasto::sim {

// SplitMix64 finaliser (Steele, Lea & Flood, "Fast splittable pseudorandom number
// generators", OOPSLA 2014): a bijective 64-bit mix used to derive independent seeds.
inline uint64_t Mix64(uint64_t z) {
  z += 0x9E3779B97F4A7C15ull;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

// Streams: which part of the simulation draws the numbers.  Distinct streams never share a
// generator state even for the same row.
enum class Stream : uint32_t {
  kPainting = 1,  // stroke layout
  kFrame = 2,     // noise of painting frames (index = frame)
  kWhite = 3,     // noise of white-board frames (index = lamp)
  kDark = 4,      // noise of the dark frame
  kCalib = 5,     // calibration scenes
};

// xoshiro256** (Blackman & Vigna 2018, public-domain reference description), seeded by
// SplitMix64 from (seed, stream, index, row).  Period 2^256 − 1; 4 words of state.
class Rng {
 public:
  Rng(uint64_t seed, Stream stream, uint32_t index, uint32_t row);

  uint64_t NextU64();
  // Uniform on the open interval (0, 1): never 0, so log() is safe.
  double Uniform();
  // Standard normal by Marsaglia's polar method (one value per call; the second is kept).
  double Normal();
  // Poisson(mean) variate: exact below kPoissonNormalAbove (inversion, then Hörmann's PTRS),
  // the normal approximation above (see rng.cpp).
  int64_t Poisson(double mean);

 private:
  uint64_t s_[4];
  double spare_normal_ = 0.0;
  bool has_spare_ = false;
};

inline constexpr double kPoissonNormalAbove = 1000.0;

// ln k! for k ≥ 0: a table below 16, Stirling's series above (absolute error < 1e-12).
double LogFactorial(int64_t k);

}  // namespace impasto::sim
