// 16-bit host storage of Adam moments (--host-precision): the values are stored in fp16 or bf16 and
// widened to fp32 for the arithmetic, then rounded back (round to nearest, ties to even).
//
// Why the moments are not stored as they are in fp16: measured on the demo capture after 3000 steps
// (docs/accuracy.md), 99.8% of the SH exp_avg_sq values are below 3e-8 and would round to zero in fp16
// (its smallest subnormal is 6e-8, its smallest normal 6.1e-5), and half of the exp_avg values too.
// So fp16 stores m and sqrt(v), both in units of the gradient, multiplied by 2^22 (an exact power of two):
// the normal range then covers |g| in [1.5e-11, 1.6e-2] and the subnormals reach 1.4e-14. Values beyond
// the largest finite fp16 saturate there (never inf); Adam's step m / sqrt(v) keeps its sign and stays
// bounded. bf16 has fp32's exponent range, so it stores m and v as they are (v itself, not sqrt(v): one
// rounding of v is half the relative error on sqrt(v) that one rounding of sqrt(v) is).
// Relative rounding error per store: fp16 2^-11 (4.9e-4), bf16 2^-8 (3.9e-3).
#pragma once
#include <cmath>
#include <cstdint>
#include <cstring>

#include "gsscale/train_config.h"

namespace gss {

inline const char* host_precision_name(HostPrecision p) {
  return p == HostPrecision::fp16 ? "fp16" : p == HostPrecision::bf16 ? "bf16" : "fp32";
}

inline size_t host_precision_bytes(HostPrecision p) { return p == HostPrecision::fp32 ? 4 : 2; }

// Which moment an array holds: the second moment is stored as sqrt(v) in fp16.
enum class MomentKind { first, second };

namespace half_bits {

inline uint32_t bits_of(float x) {
  uint32_t u;
  std::memcpy(&u, &x, 4);
  return u;
}
inline float float_of(uint32_t u) {
  float x;
  std::memcpy(&x, &u, 4);
  return x;
}

// The conversions are written without branches (every case computed, one picked by a mask) so that the
// loops of decode_moments / encode_moments vectorize: the row updates of --host-precision run through them.
// Same bits as the branching form for every input (checked over all 2^32 floats and 2^16 halves).
inline uint32_t pick(bool c, uint32_t if_true, uint32_t if_false) {
  const uint32_t mask = 0u - uint32_t(c);
  return (if_true & mask) | (if_false & ~mask);
}

// IEEE binary16, round to nearest even; |x| above the largest finite half saturates to +-65504 (NaN stays
// NaN, inf saturates too: the callers want finite moments).
inline uint16_t fp16_from_float(float x) {
  const uint32_t u = bits_of(x);
  const uint32_t sign = (u >> 16) & 0x8000u;
  const uint32_t a = u & 0x7fffffffu;
  // Below 2^-14, a subnormal half or zero: m * 2^-24 with m = round(|x| * 2^24); |x| * 2^24 < 2^10 is exact
  // in float and the float rounding of (|x| * 2^24 + 2^23) - 2^23 is round-to-nearest-even to an integer.
  // Larger |x| convert a zero here instead (a float-to-int conversion out of range would be undefined).
  const bool small = a < 0x38800000u;
  const float scaled = float_of(pick(small, a, 0u)) * 16777216.f;
  const uint32_t subnormal = uint32_t(int32_t((scaled + 8388608.f) - 8388608.f));
  // Normal: drop 13 mantissa bits with round to nearest even, rebias the exponent (127 -> 15).
  const uint32_t normal = (a + 0x0fffu + ((a >> 13) & 1u) - 0x38000000u) >> 13;
  uint32_t r = pick(small, subnormal, normal);
  r = pick(a >= 0x477ff000u, 0x7bffu, r);  // >= 65520 rounds past 65504: saturate
  r = pick(a > 0x7f800000u, 0x7e00u, r);   // NaN
  return uint16_t(sign | r);
}

inline float float_from_fp16(uint16_t h) {
  const uint32_t sign = uint32_t(h & 0x8000u) << 16;
  const uint32_t e = (uint32_t(h) >> 10) & 0x1fu, m = h & 0x3ffu;
  const uint32_t subnormal = bits_of(float(int32_t(m)) * (1.f / 16777216.f));  // zero or m * 2^-24, exact
  uint32_t r = pick(e == 0, subnormal, ((e + 112u) << 23) | (m << 13));
  r = pick(e == 31, 0x7f800000u | (m << 13), r);  // inf, NaN
  return float_of(sign | r);
}

// bfloat16: the top half of the float, round to nearest even (NaN kept quiet).
inline uint16_t bf16_from_float(float x) {
  const uint32_t u = bits_of(x);
  return uint16_t(pick((u & 0x7fffffffu) > 0x7f800000u, (u >> 16) | 0x40u, (u + 0x7fffu + ((u >> 16) & 1u)) >> 16));
}

inline float float_from_bf16(uint16_t h) { return float_of(uint32_t(h) << 16); }

}  // namespace half_bits

// fp16 scale of m and sqrt(v) (see the top of this file).
constexpr float kFp16MomentScale = 4194304.f;  // 2^22

// Decode n stored moments into fp32. p must not be fp32.
inline void decode_moments(const uint16_t* src, float* dst, size_t n, HostPrecision p, MomentKind kind) {
  if (p == HostPrecision::bf16) {
    for (size_t i = 0; i < n; ++i) dst[i] = half_bits::float_from_bf16(src[i]);
    return;
  }
  if (kind == MomentKind::first) {
    for (size_t i = 0; i < n; ++i) dst[i] = half_bits::float_from_fp16(src[i]) * (1.f / kFp16MomentScale);  // exact
    return;
  }
  for (size_t i = 0; i < n; ++i) {
    const float x = half_bits::float_from_fp16(src[i]) * (1.f / kFp16MomentScale);
    dst[i] = x * x;
  }
}

inline void encode_moments(const float* src, uint16_t* dst, size_t n, HostPrecision p, MomentKind kind) {
  if (p == HostPrecision::bf16) {
    for (size_t i = 0; i < n; ++i) dst[i] = half_bits::bf16_from_float(src[i]);
    return;
  }
  if (kind == MomentKind::first) {
    for (size_t i = 0; i < n; ++i) dst[i] = half_bits::fp16_from_float(src[i] * kFp16MomentScale);
    return;
  }
  // std::sqrt may set errno, which keeps a loop around it scalar: take the square roots first, in blocks,
  // so the conversion loop still vectorizes.
  constexpr size_t block = 64;
  float roots[block];
  for (size_t i = 0; i < n; i += block) {
    const size_t b = n - i < block ? n - i : block;
    for (size_t k = 0; k < b; ++k) roots[k] = std::sqrt(src[i + k]) * kFp16MomentScale;
    for (size_t k = 0; k < b; ++k) dst[i + k] = half_bits::fp16_from_float(roots[k]);
  }
}

}  // namespace gss
