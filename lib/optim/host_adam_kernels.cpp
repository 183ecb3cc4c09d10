#include "optim/host_adam_kernels.h"

// No contraction of a*b+c into fma: it would round differently from the scalar path and the device kernel
// (cl/adam.cl has FP_CONTRACT OFF). GCC contracts by default wherever the target has FMA, and the AVX-512
// copy below is compiled for a target that has it, so this is unconditional.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC optimize("fp-contract=off")
#elif defined(__clang__)
#pragma clang fp contract(off)
#endif

#include <algorithm>
#include <cmath>

#if defined(__x86_64__) || defined(_M_X64)
#define GSS_HADAM_X86 1
#include <immintrin.h>
#if defined(__GNUC__) && !defined(__clang__)
#define GSS_HADAM_WIDE 1  // the AVX2 and AVX-512 copies are compiled with GCC's target pragma
#endif
#endif

namespace gss::host_adam {

namespace {

struct ScalarMath {
  static float sqrt(float x) { return std::sqrt(x); }
};

namespace scalar_path {
struct V {
  using T = float;
  static constexpr uint32_t lanes = 1;
  static T zero() { return 0.f; }
  static T set1(float x) { return x; }
  static T load(const float* p) { return *p; }
  static void store(float* p, T x) { *p = x; }
  static T add(T a, T b) { return a + b; }
  static T sub(T a, T b) { return a - b; }
  static T mul(T a, T b) { return a * b; }
  static T div(T a, T b) { return a / b; }
  static T sqrt(T a) { return std::sqrt(a); }
};
using Scal = ScalarMath;
#include "optim/host_adam_rows.inc"
}  // namespace scalar_path

#ifdef GSS_HADAM_X86
// The vector type V of one x86 width (the _mm / _mm256 / _mm512 intrinsics of the same names) and the
// tail's scalar sqrt Scal, both compiled inside the path's target region (vsqrtss there: still the
// correctly rounded sqrt).
#define GSS_HADAM_VECTOR(type, width, prefix)                                     \
  struct V {                                                                      \
    using T = type;                                                               \
    static constexpr uint32_t lanes = width;                                      \
    static T zero() { return _##prefix##_setzero_ps(); }                          \
    static T set1(float x) { return _##prefix##_set1_ps(x); }                     \
    static T load(const float* p) { return _##prefix##_loadu_ps(p); }             \
    static void store(float* p, T x) { _##prefix##_storeu_ps(p, x); }             \
    static T add(T a, T b) { return _##prefix##_add_ps(a, b); }                   \
    static T sub(T a, T b) { return _##prefix##_sub_ps(a, b); }                   \
    static T mul(T a, T b) { return _##prefix##_mul_ps(a, b); }                   \
    static T div(T a, T b) { return _##prefix##_div_ps(a, b); }                   \
    static T sqrt(T a) { return _##prefix##_sqrt_ps(a); }                         \
  };                                                                              \
  struct Scal {                                                                   \
    static float sqrt(float x) { return std::sqrt(x); }                           \
  };

namespace sse2_path {
GSS_HADAM_VECTOR(__m128, 4, mm)
#include "optim/host_adam_rows.inc"
}  // namespace sse2_path

#ifdef GSS_HADAM_WIDE
#pragma GCC push_options
#pragma GCC target("avx2")
namespace avx2_path {
GSS_HADAM_VECTOR(__m256, 8, mm256)
#include "optim/host_adam_rows.inc"
}  // namespace avx2_path
#pragma GCC pop_options

// Where the divider and square root are as wide as the vector (AMD Zen 5 measured: one 16-float vsqrtps
// or vdivps costs about what an 8-float one does), this halves the replay's arithmetic per float.
#pragma GCC push_options
#pragma GCC target("avx512f")
// GCC 12 warns that _mm512_sqrt_ps's deliberately undefined pass-through operand may be uninitialized.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
namespace avx512_path {
GSS_HADAM_VECTOR(__m512, 16, mm512)
#include "optim/host_adam_rows.inc"
}  // namespace avx512_path
#pragma GCC diagnostic pop
#pragma GCC pop_options
#endif  // GSS_HADAM_WIDE
#endif  // GSS_HADAM_X86

int detect_simd_level() {
#ifdef GSS_HADAM_X86
#ifdef GSS_HADAM_WIDE
  __builtin_cpu_init();
  if (__builtin_cpu_supports("avx512f")) return 3;
  return __builtin_cpu_supports("avx2") ? 2 : 1;
#else
  return 1;
#endif
#else
  return 0;
#endif
}

const int g_best_level = detect_simd_level();
int g_level = g_best_level;

}  // namespace

int best_simd_level() { return g_best_level; }
int simd_level() { return g_level; }
void set_simd_level(int level) { g_level = std::max(0, std::min(level, g_best_level)); }

Kernels kernels() {
#ifdef GSS_HADAM_X86
#ifdef GSS_HADAM_WIDE
  if (g_level >= 3)
    return {avx512_path::exact_row, avx512_path::approx_row, avx512_path::decode_row, avx512_path::encode_row};
  if (g_level == 2) return {avx2_path::exact_row, avx2_path::approx_row, avx2_path::decode_row, avx2_path::encode_row};
#endif
  if (g_level == 1) return {sse2_path::exact_row, sse2_path::approx_row, sse2_path::decode_row, sse2_path::encode_row};
#endif
  return {scalar_path::exact_row, scalar_path::approx_row, scalar_path::decode_row, scalar_path::encode_row};
}

}  // namespace gss::host_adam
