// The row kernels of the host Adam (HostAdam, deferred_adam.h), one copy per instruction set (scalar,
// SSE2, AVX2, AVX-512F) chosen once at run time. Every copy runs the same correctly rounded +, -, *, /
// and sqrt on every element (no FMA contraction), so all give the same bits; tests prove it by forcing
// each level with set_simd_level.
#pragma once
#include <cstdint>

#include "optim/host_precision.h"

namespace gss::host_adam {

// Per-step constants of one Adam move, as cl/adam.cl receives them (from double, rounded once).
struct MoveConsts {
  const float* step_size;  // [row floats] lr_s * column scale * sqrt(1 - b2^s) / (1 - b1^s)
  float eps_hat;           // eps * sqrt(1 - b2^s) (optim/adam.h)
};

struct RowConsts {
  float b1, one_minus_b1, b2, one_minus_b2;
  float eps;  // as configured: approx's catch-up adds it to the stale sqrt(v)
};

// n Adam moves on `width` contiguous floats, in place. Move s (0-based) uses mc[s]; the last move uses
// the gradient g (nullptr: zero), the others are zero-gradient moves (the replay of skipped steps).
using ExactFn = void (*)(float* p, float* m, float* v, const float* g, uint32_t width, const RowConsts& rc,
                         const MoveConsts* mc, int n);
// The paper's closed-form catch-up (Eq. 2-3): w_scale (per float, nullptr when nothing was skipped) moves
// the weight by w_scale * m / (sqrt(v) + eps) with the stale moments; then with `cur` the moments are
// scaled by m_scale, v_scale together with the gradient and the current move is applied, without `cur`
// (flush) they are only scaled.
using ApproxFn = void (*)(float* p, float* m, float* v, const float* g, uint32_t width, const RowConsts& rc,
                          const float* w_scale, float m_scale, float v_scale, const MoveConsts* cur);

// decode_moments / encode_moments (host_precision.h) on n values, vectorized: the same bits.
using DecodeFn = void (*)(const uint16_t* src, float* dst, uint32_t n, HostPrecision p, MomentKind kind);
using EncodeFn = void (*)(const float* src, uint16_t* dst, uint32_t n, HostPrecision p, MomentKind kind);

// The kernels of one instruction set.
struct Kernels {
  ExactFn exact;
  ApproxFn approx;
  DecodeFn decode;
  EncodeFn encode;
};

Kernels kernels();  // those of simd_level()

// 0 scalar, 1 SSE2, 2 AVX2, 3 AVX-512F: the widest this CPU and build have, and the one in use.
int best_simd_level();
int simd_level();
void set_simd_level(int level);  // clamped to [0, best_simd_level()]

}  // namespace gss::host_adam
