#include "render/fast_encode.h"

#include <bit>
#include <cfloat>
#include <cmath>

#include "render/fast_simd.h"
#include "spectral/colour.h"

namespace impasto::render::fast {

namespace {

constexpr float kKnee = 0.0031308f;  // IEC 61966-2-1: linear segment up to here
constexpr float kSlope = 12.92f;
// Float bits of 2^-9, the table's first cell; a float's bits above it, shifted right by
// kFracBits, are the cell index (exponent and the top 8 mantissa bits), the rest the
// position inside the cell.
constexpr int32_t kFirstBits = (127 - SrgbTable::kOctaves) << 23;
constexpr int kFracBits = 23 - 8;
static_assert(SrgbTable::kCellsPerOctave == 1 << 8);

// The inline core of EncodeSrgb, so the row loops below vectorise it (gathers from the
// table).  v in [0, 1]; below 2^-9 the cell index is clamped to 0 as an integer (a float
// clamp lets GCC turn the address into a select, which it cannot gather) and the knee's
// linear segment is taken instead.
IMPASTO_CLONE_INLINE float Encode(const float* __restrict value, const float* __restrict slope,
                                  float v) {
  int32_t bits = std::bit_cast<int32_t>(v) - kFirstBits;
  bits = bits > 0 ? bits : 0;
  const int32_t cell = bits >> kFracBits;
  const float frac = static_cast<float>(bits & ((1 << kFracBits) - 1)) * (1.0f / (1 << kFracBits));
  const float curve = value[cell] + frac * slope[cell];
  // Blend by 0/1 weights, exact (1·a + 0·b = a for finite b), not a select: with a select GCC
  // makes the table load conditional, a masked gather it cannot vectorise.
  const float linear = v <= kKnee ? 1.0f : 0.0f;
  return linear * (kSlope * v) + (1.0f - linear) * curve;
}

// 1 where v is NaN (fails every comparison) or ±Inf (exceeds DBL_MAX), else 0: an integer
// so the row loops OR-reduce it (GCC vectorises integer, not bool, reductions).
inline uint64_t NonFinite(double v) { return std::abs(v) <= DBL_MAX ? 0u : 1u; }

// Rounded to float as a float frame would hold it, then clamped to [0, 1] on the float's
// bits (non-negative floats order as their bit patterns): integer min/max stay arithmetic,
// where a float select lets GCC split the loop at v = 0 and v = 1 and give up vectorising.
// NaN (reported by the caller's finiteness flag) lands on 0 or 1.
IMPASTO_CLONE_INLINE float Clamp01(double o) {
  int32_t bits = std::bit_cast<int32_t>(static_cast<float>(o));
  bits = bits > 0 ? bits : 0;
  bits = bits < 0x3f800000 ? bits : 0x3f800000;  // 1.0f
  return std::bit_cast<float>(bits);
}
template <typename T>
IMPASTO_CLONE_INLINE T Code(float v, double max) {
  return static_cast<T>(static_cast<int32_t>(static_cast<double>(v) * max + 0.5));
}

// One channel's codes into a plain int32 array: unit-stride loops GCC vectorises (the
// interleaved 8-bit store below does not; nor does it vectorise the finiteness OR in the
// same loop as the int32 codes, hence its own pass over the L1-resident values).
IMPASTO_CLONE_INLINE uint64_t ChannelCodes(const double* __restrict o, int n,
                                           const float* __restrict value,
                                           const float* __restrict slope, double max,
                                           int32_t* __restrict codes) {
  uint64_t bad = 0;
  for (int x = 0; x < n; ++x) bad |= NonFinite(o[x]);
  if (value) {
    for (int x = 0; x < n; ++x) {
      codes[x] = Code<int32_t>(Encode(value, slope, Clamp01(o[x])), max);
    }
  } else {
    for (int x = 0; x < n; ++x) codes[x] = Code<int32_t>(Clamp01(o[x]), max);
  }
  return bad;
}

template <typename T>
IMPASTO_CLONE_INLINE bool StoreEncoded(const double* __restrict o0, const double* __restrict o1,
                         const double* __restrict o2, int n, const SrgbTable* table, double max,
                         T* __restrict out) {
  constexpr int kChunk = 256;  // 3 KB of codes on the stack, in L1 for the interleave
  alignas(64) int32_t c0[kChunk], c1[kChunk], c2[kChunk];
  const float* value = table ? table->value() : nullptr;
  const float* slope = table ? table->slope() : nullptr;
  uint64_t bad = 0;
  for (int x0 = 0; x0 < n; x0 += kChunk) {
    const int m = n - x0 < kChunk ? n - x0 : kChunk;
    bad |= ChannelCodes(o0 + x0, m, value, slope, max, c0);
    bad |= ChannelCodes(o1 + x0, m, value, slope, max, c1);
    bad |= ChannelCodes(o2 + x0, m, value, slope, max, c2);
    T* p = out + 3 * static_cast<size_t>(x0);
    for (int x = 0; x < m; ++x) {
      p[3 * x + 0] = static_cast<T>(c0[x]);
      p[3 * x + 1] = static_cast<T>(c1[x]);
      p[3 * x + 2] = static_cast<T>(c2[x]);
    }
  }
  return bad == 0;
}

}  // namespace

SrgbTable::SrgbTable() {
  for (int i = 0; i < kSize; ++i) {
    const double start = std::ldexp(1.0 + (i % kCellsPerOctave) / double(kCellsPerOctave),
                                    i / kCellsPerOctave - kOctaves);
    const double end = std::ldexp(1.0 + (i % kCellsPerOctave + 1) / double(kCellsPerOctave),
                                  i / kCellsPerOctave - kOctaves);
    const double f0 = spectral::SrgbEncode(start);
    value_[i] = static_cast<float>(f0);
    slope_[i] = i + 1 < kSize ? static_cast<float>(spectral::SrgbEncode(end) - f0) : 0.0f;
  }
}

const SrgbTable& GetSrgbTable() {
  static const SrgbTable table;
  return table;
}

float EncodeSrgb(const SrgbTable& table, float v) {
  v = v < 0.0f ? 0.0f : (v > 1.0f ? 1.0f : v);
  return Encode(table.value(), table.slope(), v);
}

IMPASTO_WIDE_LOOPS
bool StoreRowFloat(const double* o0, const double* o1, const double* o2, int n, float* out) {
  uint32_t bad = 0;
  for (int x = 0; x < n; ++x) {
    const float c0 = static_cast<float>(o0[x]), c1 = static_cast<float>(o1[x]),
                c2 = static_cast<float>(o2[x]);
    out[3 * x + 0] = c0;
    out[3 * x + 1] = c1;
    out[3 * x + 2] = c2;
    // NaN fails every comparison; ±Inf (or a double beyond float range) exceeds FLT_MAX.
    bad |= (std::abs(c0) <= FLT_MAX ? 0u : 1u) | (std::abs(c1) <= FLT_MAX ? 0u : 1u) |
           (std::abs(c2) <= FLT_MAX ? 0u : 1u);
  }
  return bad == 0;
}

IMPASTO_WIDE_LOOPS
bool StoreRowU8(const double* o0, const double* o1, const double* o2, int n,
                const SrgbTable* table, uint8_t* out) {
  return StoreEncoded(o0, o1, o2, n, table, 255.0, out);
}

IMPASTO_WIDE_LOOPS
bool StoreRowU16(const double* o0, const double* o1, const double* o2, int n,
                 const SrgbTable* table, uint16_t* out) {
  return StoreEncoded(o0, o1, o2, n, table, 65535.0, out);
}

}  // namespace impasto::render::fast
