// Shared prelude of every gsscale program (the program cache prepends it to each stage's source).
// Small math helpers as f / f_vjp pairs, on lanes (cl/lanes.cl; one float each unless a program sets GSS_LANES).
#define GSS_TILE 16
#define GSS_ALPHA_MIN (1.0f / 255.0f)
#define GSS_ALPHA_MAX 0.999f
#define GSS_T_MIN 1e-4f

// Transcendentals of the render kernels. Programs built with GSS_FAST_MATH (and -cl-fast-relaxed-math, see
// KernelPrecision in lib/runtime/context.h) use the native_ versions: faster, with implementation-defined
// accuracy. The default build keeps the correctly specified ones (its numbers are the golden ones).
#ifdef GSS_FAST_MATH
#define GSS_EXP native_exp
#define GSS_LOG native_log
#define GSS_SQRT native_sqrt
#else
#define GSS_EXP exp
#define GSS_LOG log
#define GSS_SQRT sqrt
#endif

#include "lanes.cl"

// A 3x3 matrix per lane (cl/lanes.cl), row-major.
typedef struct {
  lanef m[9];
} mat3;

LANES_INLINE mat3 mat3_mul(mat3 a, mat3 b) {
  mat3 r;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      r.m[3 * i + j] = a.m[3 * i] * b.m[j] + a.m[3 * i + 1] * b.m[3 + j] + a.m[3 * i + 2] * b.m[6 + j];
  return r;
}

LANES_INLINE mat3 mat3_transpose(mat3 a) {
  mat3 r;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) r.m[3 * i + j] = a.m[3 * j + i];
  return r;
}

// A quaternion (w, x, y, z) per lane.
typedef struct {
  lanef w, x, y, z;
} quat;

// dot() of the float4s (w, x, y, z) as PoCL computes it (rounded products, summed in pairs), so the
// one-lane and the 16-lane builds agree with the float4 arithmetic this replaced.
LANES_INLINE lanef quat_dot(quat a, quat b) {
  const lanef pw = a.w * b.w, px = a.x * b.x, py = a.y * b.y, pz = a.z * b.z;  // separate: not fused
  return (pw + px) + (py + pz);
}

// Rotation matrix of a unit quaternion.
LANES_INLINE mat3 quat_to_rotmat(quat q) {
  const lanef w = q.w, x = q.x, y = q.y, z = q.z;
  mat3 r;
  r.m[0] = 1.f - 2.f * (y * y + z * z);
  r.m[1] = 2.f * (x * y - w * z);
  r.m[2] = 2.f * (x * z + w * y);
  r.m[3] = 2.f * (x * y + w * z);
  r.m[4] = 1.f - 2.f * (x * x + z * z);
  r.m[5] = 2.f * (y * z - w * x);
  r.m[6] = 2.f * (x * z - w * y);
  r.m[7] = 2.f * (y * z + w * x);
  r.m[8] = 1.f - 2.f * (x * x + y * y);
  return r;
}

// Gradient on the unit quaternion from the gradient v_r on its rotation matrix.
LANES_INLINE quat quat_to_rotmat_vjp(quat q, mat3 v_r) {
  const lanef w = q.w, x = q.x, y = q.y, z = q.z;
  const lanef* g = v_r.m;
  quat v;
  v.w = 2.f * (x * (g[7] - g[5]) + y * (g[2] - g[6]) + z * (g[3] - g[1]));
  v.x = 2.f * (-2.f * x * (g[4] + g[8]) + y * (g[3] + g[1]) + z * (g[6] + g[2]) + w * (g[7] - g[5]));
  v.y = 2.f * (x * (g[3] + g[1]) - 2.f * y * (g[0] + g[8]) + z * (g[7] + g[5]) + w * (g[2] - g[6]));
  v.z = 2.f * (x * (g[6] + g[2]) + y * (g[7] + g[5]) - 2.f * z * (g[0] + g[4]) + w * (g[3] - g[1]));
  return v;
}

// q / max(|q|, 1e-12), as torch's F.normalize: a zero quaternion stays zero (identity rotation above).
LANES_INLINE quat normalize_quat(quat q, lanef* inv_norm, lanef* norm) {
  *norm = sqrt(quat_dot(q, q));
  *inv_norm = 1.f / fmax(*norm, 1e-12f);
  quat r = {q.w * *inv_norm, q.x * *inv_norm, q.y * *inv_norm, q.z * *inv_norm};
  return r;
}

// Gradient on the raw quaternion from the gradient on the normalized one: where the norm was clamped the
// map is q * const, otherwise the tangent projection.
LANES_INLINE quat normalize_quat_vjp(quat qn, lanef inv_norm, lanei norm_clamped, quat v_qn) {
  const lanef t = quat_dot(v_qn, qn);
  quat r;
  r.w = select((v_qn.w - t * qn.w) * inv_norm, v_qn.w * inv_norm, norm_clamped);
  r.x = select((v_qn.x - t * qn.x) * inv_norm, v_qn.x * inv_norm, norm_clamped);
  r.y = select((v_qn.y - t * qn.y) * inv_norm, v_qn.y * inv_norm, norm_clamped);
  r.z = select((v_qn.z - t * qn.z) * inv_norm, v_qn.z * inv_norm, norm_clamped);
  return r;
}

// The rasterizer's pixel rows (raster_fwd.cl, raster_bwd.cl), for programs built with -DGSS_PIX=P: each
// work-item owns P consecutive pixels of a tile row as one vector (P = 16 on CPUs, 1 on GPUs; see
// lib/render/raster.cpp).
#ifdef GSS_PIX
#define NX (GSS_TILE / GSS_PIX)  // work-items per tile row
#define NITEMS (NX * GSS_TILE)   // work-items per tile

// The rasterizer's arithmetic type: float, or double for programs built with GSS_FP64 (cl_khr_fp64; see
// KernelPrecision). Buffers and local staging stay float either way; only the compositing, T restoration
// and gradient sums run in `real`. R_ALPHA_MAX / R_ALPHA_MIN / R_T_MIN are the clamp and stop constants in
// that type (the fp64 build uses the float64 reference's exact 0.999, 1/255, 1e-4).
#ifdef GSS_FP64
#pragma OPENCL EXTENSION cl_khr_fp64 : enable
typedef double real;
typedef double2 real2;
typedef double4 real4;
typedef double8 real8;
typedef double16 real16;
#define convert_real8 convert_double8
#define REXP exp  // native_ functions are float only
#define R_ALPHA_MAX 0.999
#define R_ALPHA_MIN (1.0 / 255.0)
#define R_T_MIN 1e-4
#else
typedef float real;
typedef float2 real2;
typedef float4 real4;
typedef float8 real8;
typedef float16 real16;
#define convert_real8 convert_float8
#define REXP GSS_EXP
#define R_ALPHA_MAX GSS_ALPHA_MAX
#define R_ALPHA_MIN GSS_ALPHA_MIN
#define R_T_MIN GSS_T_MIN
#endif

// Fixed pairwise trees: the same order every run.
inline real hsum_r4(real4 v) {
  const real2 s = v.lo + v.hi;
  return s.x + s.y;
}
inline real hsum_r8(real8 v) { return hsum_r4(v.lo + v.hi); }
inline real hsum_r16(real16 v) { return hsum_r8(v.lo + v.hi); }

// OR trees over mask lanes (ANY below), for int lanes (float arithmetic) and long lanes (double).
inline int any_lanes4(int4 m) {
  const int2 a = m.lo | m.hi;
  return (a.x | a.y) != 0;
}
inline int any_lanes8(int8 m) { return any_lanes4(m.lo | m.hi); }
inline int any_lanes16(int16 m) { return any_lanes8(m.lo | m.hi); }
inline int any_lanesl4(long4 m) {
  const long2 a = m.lo | m.hi;
  return (a.x | a.y) != 0;
}
inline int any_lanesl8(long8 m) { return any_lanesl4(m.lo | m.hi); }
inline int any_lanesl16(long16 m) { return any_lanesl8(m.lo | m.hi); }

// realv: GSS_PIX pixels of a row in the arithmetic type; intv: as many ints; maskv: the masks comparisons
// of realv give (long lanes for double). Masks are only combined with &, |, select() and ANY, which work
// for vectors (-1 lanes) and scalars (1). VLOAD / VSTORE move GSS_PIX consecutive values of a private
// array; convert_realv / convert_floatv / convert_intv / convert_maskv convert between the lane types.
#if GSS_PIX == 1
typedef real realv;
typedef int intv;
#ifdef GSS_FP64
typedef long maskv;
#define convert_maskv convert_long
#define convert_realv convert_double
#else
typedef int maskv;
#define convert_maskv convert_int
#define convert_realv convert_float
#endif
#define VLOAD(p) ((p)[0])
#define VSTORE(v, p) ((p)[0] = (v))
#define ANY(m) ((m) != 0)
#define LANES ((intv)(0))
#define convert_floatv convert_float
#define convert_intv convert_int
#define HSUM(v) (v)
#else
#if GSS_PIX == 4
#define GSS_VEC(t) t##4
#define VLOAD(p) vload4(0, p)
#define VSTORE(v, p) vstore4(v, 0, p)
#define LANES ((intv)(0, 1, 2, 3))
#define HSUM hsum_r4
#elif GSS_PIX == 8
#define GSS_VEC(t) t##8
#define VLOAD(p) vload8(0, p)
#define VSTORE(v, p) vstore8(v, 0, p)
#define LANES ((intv)(0, 1, 2, 3, 4, 5, 6, 7))
#define HSUM hsum_r8
#elif GSS_PIX == 16
#define GSS_VEC(t) t##16
#define VLOAD(p) vload16(0, p)
#define VSTORE(v, p) vstore16(v, 0, p)
#define LANES ((intv)(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15))
#define HSUM hsum_r16
#else
#error "GSS_PIX must be 1, 4, 8 or 16"
#endif
typedef GSS_VEC(real) realv;
typedef GSS_VEC(int) intv;
#ifdef GSS_FP64
typedef GSS_VEC(long) maskv;
#define convert_maskv GSS_VEC(convert_long)
#define convert_realv GSS_VEC(convert_double)
#else
typedef GSS_VEC(int) maskv;
#define convert_maskv GSS_VEC(convert_int)
#define convert_realv GSS_VEC(convert_float)
#endif
// Any lane set, for masks whose lanes are 0 or -1: an OR tree. PoCL's any() tests the lanes one by one
// with a branch each, which cost more than the arithmetic of a row that skips a Gaussian.
#ifdef GSS_FP64
#define ANY(m) GSS_VEC(any_lanesl)(m)
#else
#define ANY(m) GSS_VEC(any_lanes)(m)
#endif
#define convert_floatv GSS_VEC(convert_float)
#define convert_intv GSS_VEC(convert_int)
#endif

// sigma above which o e^-sigma < 1/255 for certain (1e-3 of margin covers exp/log rounding); NaN -> no cut.
inline float sigma_cut(float opacity) {
  const float cut = GSS_LOG(opacity * 255.f) + 1e-3f;
  return isnan(cut) ? INFINITY : cut;
}

// Half-height of the band of rows a Gaussian can reach in a tile whose pixel centres start at x0 + 0.5: on
// a row with |mean.y - (y + 0.5)| > the returned value, every pixel's float sigma is above `cut`, so the
// row skips the Gaussian without its vector math (the same decisions as evaluating it). Along a row the
// exact sigma is at least 0.5 k dy^2, k = c - b^2 / a (the conic is positive definite); the float sigma of
// a pixel is within eps (0.5 |a| dx^2 + 0.5 c dy^2 + |b dx dy|) of it (a few roundings, eps is 20x that),
// |dx| <= X over the tile's columns. The band is the larger root of 0.5 (k - eps c) y^2 - eps |b| X y -
// (cut + 0.5 eps |a| X^2), grown for its own rounding. Where that bound does not hold, or a value is
// NaN, infinite or too large for a finite root: FLT_MAX, never skip (finite, so that fast-math builds,
// which may assume no infinities, keep the comparison).
inline float row_reach(float2 mean, float3 conic, float cut, float x0) {
#ifdef GSS_NO_ROW_REACH
  return FLT_MAX;  // every row evaluates every Gaussian (lib/render/raster.cpp, GSS_RASTER_ROW_REACH=0)
#endif
  const float eps = 1e-5f;
  const float a = conic.x, b = conic.y, c = conic.z;
  const float X = fmax(fabs(mean.x - (x0 + 0.5f)), fabs(mean.x - (x0 + (GSS_TILE - 0.5f))));
  const float k = c - b * b / a - eps * c;
  const float A = 0.5f * (k - eps * c), B = eps * fabs(b) * X, C = cut + 0.5f * eps * fabs(a) * X * X;
  // The bounds on A, B and C keep the root finite.
  if (!(a > 0.f && A > 1e-20f && C >= 0.f && B < 1e15f && C < 1e15f)) return FLT_MAX;
  return (B + sqrt(B * B + 4.f * A * C)) / (2.f * A) * (1.f + 1e-4f) + 1e-3f;
}
#endif  // GSS_PIX
