// The output stage of the fused render pass (fast_render.h): a row of linear values in the
// output space, held as three double arrays, written to the frame once — as float, or
// clamped to [0, 1], put through the sRGB transfer (IEC 61966-2-1) when asked and quantised
// to 8 or 16 bits.  Wide loops, picked at run time for AVX-512, AVX2 or baseline x86-64.
#pragma once

#include <array>
#include <cstdint>

namespace impasto::render::fast {

// The sRGB transfer of IEC 61966-2-1 (spectral::SrgbEncode) on [0, 1] as a table: 12.92·v
// below the knee v ≤ 0.0031308, above it linear interpolation between exact values at 256
// points per octave over [2^-9, 1].  Interpolation error of f(v) = 1.055 v^(1/2.4) − 0.055
// on a cell of width h = a/256 is ≤ h²/8 · |f''| = 1.055 · 0.2431 a^0.4167 / (8 · 256²)
// ≤ 4.9e-7 (largest in the top octave); float rounding of the table and the lerp adds
// ≤ 2e-7, so |EncodeSrgb(v) − SrgbEncode(v)| ≤ 7e-7 on [0, 1]: 0.05 of a 16-bit code.
// Measured over every float in [0, 1]: 4.2e-7 (at v = 0.503); codes moved by one: 0.00012 %
// at 8 bits, 0.026 % at 16 bits.  fast_kernel_test.cpp checks ≤ 1e-6 on 2.7 million floats.
class SrgbTable {
 public:
  SrgbTable();
  static constexpr int kCellsPerOctave = 256;
  static constexpr int kOctaves = 9;  // [2^-9, 1]
  static constexpr int kSize = kCellsPerOctave * kOctaves + 1;
  const float* value() const { return value_.data(); }
  const float* slope() const { return slope_.data(); }

 private:
  std::array<float, kSize> value_{};  // f at the start of each cell (and at v = 1)
  std::array<float, kSize> slope_{};  // f(end) − f(start) of each cell (0 for the last)
};
const SrgbTable& GetSrgbTable();

// One linear value in [0, 1] to its sRGB encoding through the table (scalar reference of
// the row loops below, for tests).
float EncodeSrgb(const SrgbTable& table, float v);

// Row stores: o0..o2 the three channels of n pixels; written interleaved (RGB RGB ...).
// Each returns false when any value is NaN or ±Inf (nothing non-finite leaves the renderer;
// an integer frame would otherwise hide it by clamping).
bool StoreRowFloat(const double* o0, const double* o1, const double* o2, int n, float* out);
// Integer frames: code = ⌊max · E(clamp(v, 0, 1)) + 0.5⌋ with E the table's sRGB encoding
// when `table` is not null, else the identity — render_io.cpp Quantise's rounding.
bool StoreRowU8(const double* o0, const double* o1, const double* o2, int n,
                const SrgbTable* table, uint8_t* out);
bool StoreRowU16(const double* o0, const double* o1, const double* o2, int n,
                 const SrgbTable* table, uint16_t* out);

}  // namespace impasto::render::fast
