// Per-Gaussian kernels with explicit SIMD lanes. A program built with -DGSS_LANES=16 gives each work-item
// 16 consecutive Gaussians as the lanes of float16 values (a CPU device runs a work-group as a loop over
// its work-items, and PoCL leaves the projection's scalar code unvectorized); without it (GPUs) a lane is
// one float and a work-item one Gaussian. The arithmetic is the same per lane either way: the two builds
// give the same bits (test/ops/test_project.cpp). lib/render/lanes.h picks the width.
// Comparisons give lane masks (-1 / 0 in vectors, 1 / 0 in scalars); `select` and `?:` take either.

#ifndef GSS_LANES
#define GSS_LANES 1
#endif

#if GSS_LANES == 16
typedef float16 lanef;
typedef int16 lanei;
#define LANE_ALL(m) all(m)
#define convert_lanef convert_float16
#define convert_lanei convert_int16
#define as_lanei as_int16
#define as_lanef as_float16
#elif GSS_LANES == 1
typedef float lanef;
typedef int lanei;
#define LANE_ALL(m) ((m) != 0)
#define convert_lanef convert_float
#define convert_lanei convert_int
#define as_lanei as_int
#define as_lanef as_float
#else
#error "GSS_LANES must be 1 or 16"
#endif
#define LANE_ZERO ((lanef)(0.f))

// Lane functions are always inlined: a float16 struct returned through memory wants 64-byte alignment,
// which a CPU device's work-item stack need not give (and the call would cost more than the math).
#define LANES_INLINE inline __attribute__((always_inline))

// exp of three values per lane, as the projection takes it of a log-scale: as one float3 without lanes.
// PoCL's vector exp is not its scalar exp (about 1% of results differ by an ulp), but it gives the same bits
// at every vector width, so the float16 lanes of a CPU build match the float3 of the one-lane build.
LANES_INLINE void exp3_lanes(lanef* x, lanef* y, lanef* z) {
#if GSS_LANES == 16
  *x = GSS_EXP(*x);
  *y = GSS_EXP(*y);
  *z = GSS_EXP(*z);
#else
  const float3 e = GSS_EXP((float3)(*x, *y, *z));
  *x = e.x;
  *y = e.y;
  *z = e.z;
#endif
}

// A lane value from / to a private array of GSS_LANES floats (lane k at [k]), for the per-lane scalar parts.
#if GSS_LANES == 16
#define LANES_FROM(arr) vload16(0, arr)
#define LANES_TO(v, arr) vstore16(v, 0, arr)
#else
#define LANES_FROM(arr) ((arr)[0])
#define LANES_TO(v, arr) ((arr)[0] = (v))
#endif

// The scalar exp on each lane, where the result must keep the bits of a scalar exp elsewhere.
LANES_INLINE lanef scalar_exp_lanes(lanef x) {
#if GSS_LANES == 16
  float v[16];
  vstore16(x, 0, v);
  for (int k = 0; k < 16; ++k) v[k] = GSS_EXP(v[k]);
  return vload16(0, v);
#else
  return GSS_EXP(x);
#endif
}

#if GSS_LANES == 16
// The w float16 vectors holding rows g0 .. g0 + 15 of a [N, w] float array (1 <= w <= 4): row k at floats
// w k .. w k + w - 1. Rows at or past n read row n - 1.
LANES_INLINE void load_block(const __global float* p, uint g0, uint n, uint w, float16* v) {
  if (g0 + 16 <= n) {
    for (uint j = 0; j < w; ++j) v[j] = vload16(j, p + w * g0);
    return;
  }
  float t[64];
  for (uint k = 0; k < 16; ++k)
    for (uint c = 0; c < w; ++c) t[w * k + c] = p[(size_t)min(g0 + k, n - 1) * w + c];
  for (uint j = 0; j < w; ++j) v[j] = vload16(j, t);
}

// The rows below n of such a block written back.
LANES_INLINE void store_block(const float16* v, uint g0, uint n, uint w, __global float* p) {
  if (g0 + 16 <= n) {
    for (uint j = 0; j < w; ++j) vstore16(v[j], j, p + w * g0);
    return;
  }
  float t[64];
  for (uint j = 0; j < w; ++j) vstore16(v[j], j, t);
  for (uint k = 0; g0 + k < n; ++k)
    for (uint c = 0; c < w; ++c) p[(size_t)(g0 + k) * w + c] = t[w * k + c];
}
#endif

// Rows g0 .. g0 + GSS_LANES - 1 of [N, w] float arrays, as w lane values (one per column). Rows at or past
// n read row n - 1 (their lanes are computed and never stored).
LANES_INLINE lanef load_rows1(const __global float* p, uint g0, uint n) {
#if GSS_LANES == 16
  float16 v[1];
  load_block(p, g0, n, 1, v);
  return v[0];
#else
  return p[g0];
#endif
}

LANES_INLINE void load_rows3(const __global float* p, uint g0, uint n, lanef* x, lanef* y, lanef* z) {
#if GSS_LANES == 16
  float16 v[3];
  load_block(p, g0, n, 3, v);
  const float16 a = v[0], b = v[1], c = v[2];
  // Stride-3 deinterleave: the first shuffle takes a column's elements of a and b, the second those of c.
  *x = shuffle2(shuffle2(a, b, (uint16)(0, 3, 6, 9, 12, 15, 18, 21, 24, 27, 30, 0, 0, 0, 0, 0)), c,
                (uint16)(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 17, 20, 23, 26, 29));
  *y = shuffle2(shuffle2(a, b, (uint16)(1, 4, 7, 10, 13, 16, 19, 22, 25, 28, 31, 0, 0, 0, 0, 0)), c,
                (uint16)(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 18, 21, 24, 27, 30));
  *z = shuffle2(shuffle2(a, b, (uint16)(2, 5, 8, 11, 14, 17, 20, 23, 26, 29, 0, 0, 0, 0, 0, 0)), c,
                (uint16)(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 16, 19, 22, 25, 28, 31));
#else
  const float3 v = vload3(g0, p);
  *x = v.x;
  *y = v.y;
  *z = v.z;
#endif
}

LANES_INLINE void load_rows2(const __global float* p, uint g0, uint n, lanef* x, lanef* y) {
#if GSS_LANES == 16
  float16 v[2];
  load_block(p, g0, n, 2, v);
  const float16 a = v[0], b = v[1];
  *x = (float16)(a.even, b.even);
  *y = (float16)(a.odd, b.odd);
#else
  const float2 v = vload2(g0, p);
  *x = v.x;
  *y = v.y;
#endif
}

LANES_INLINE void load_rows4(const __global float* p, uint g0, uint n, lanef* x, lanef* y, lanef* z, lanef* w) {
#if GSS_LANES == 16
  float16 v[4];
  load_block(p, g0, n, 4, v);
  const float16 a = v[0], b = v[1], c = v[2], d = v[3];
  const float16 ab_even = (float16)(a.even, b.even), ab_odd = (float16)(a.odd, b.odd);
  const float16 cd_even = (float16)(c.even, d.even), cd_odd = (float16)(c.odd, d.odd);
  *x = (float16)(ab_even.even, cd_even.even);
  *y = (float16)(ab_odd.even, cd_odd.even);
  *z = (float16)(ab_even.odd, cd_even.odd);
  *w = (float16)(ab_odd.odd, cd_odd.odd);
#else
  const float4 v = vload4(g0, p);
  *x = v.x;
  *y = v.y;
  *z = v.z;
  *w = v.w;
#endif
}

// The lanes of rows below n written back, w columns interleaved.
LANES_INLINE void store_rows1(lanef x, uint g0, uint n, __global float* p) {
#if GSS_LANES == 16
  const float16 v[1] = {x};
  store_block(v, g0, n, 1, p);
#else
  p[g0] = x;
#endif
}

LANES_INLINE void store_rows2(lanef x, lanef y, uint g0, uint n, __global float* p) {
#if GSS_LANES == 16
  const float16 a = shuffle2(x, y, (uint16)(0, 16, 1, 17, 2, 18, 3, 19, 4, 20, 5, 21, 6, 22, 7, 23));
  const float16 b = shuffle2(x, y, (uint16)(8, 24, 9, 25, 10, 26, 11, 27, 12, 28, 13, 29, 14, 30, 15, 31));
  const float16 v[2] = {a, b};
  store_block(v, g0, n, 2, p);
#else
  vstore2((float2)(x, y), g0, p);
#endif
}

LANES_INLINE void store_rows3(lanef x, lanef y, lanef z, uint g0, uint n, __global float* p) {
#if GSS_LANES == 16
  const float16 a = shuffle2(shuffle2(x, y, (uint16)(0, 16, 0, 1, 17, 0, 2, 18, 0, 3, 19, 0, 4, 20, 0, 5)), z,
                             (uint16)(0, 1, 16, 3, 4, 17, 6, 7, 18, 9, 10, 19, 12, 13, 20, 15));
  const float16 b = shuffle2(shuffle2(x, y, (uint16)(21, 0, 6, 22, 0, 7, 23, 0, 8, 24, 0, 9, 25, 0, 10, 26)), z,
                             (uint16)(0, 21, 2, 3, 22, 5, 6, 23, 8, 9, 24, 11, 12, 25, 14, 15));
  const float16 c = shuffle2(shuffle2(x, y, (uint16)(0, 11, 27, 0, 12, 28, 0, 13, 29, 0, 14, 30, 0, 15, 31, 0)), z,
                             (uint16)(26, 1, 2, 27, 4, 5, 28, 7, 8, 29, 10, 11, 30, 13, 14, 31));
  const float16 v[3] = {a, b, c};
  store_block(v, g0, n, 3, p);
#else
  vstore3((float3)(x, y, z), g0, p);
#endif
}

LANES_INLINE void store_rows4(lanef x, lanef y, lanef z, lanef w, uint g0, uint n, __global float* p) {
#if GSS_LANES == 16
  // Interleave x with z and y with w, then those two: rows (x, y, z, w).
  const uint16 lo = (uint16)(0, 16, 1, 17, 2, 18, 3, 19, 4, 20, 5, 21, 6, 22, 7, 23);
  const uint16 hi = (uint16)(8, 24, 9, 25, 10, 26, 11, 27, 12, 28, 13, 29, 14, 30, 15, 31);
  const float16 xz_lo = shuffle2(x, z, lo), xz_hi = shuffle2(x, z, hi);
  const float16 yw_lo = shuffle2(y, w, lo), yw_hi = shuffle2(y, w, hi);
  const float16 a = shuffle2(xz_lo, yw_lo, lo), b = shuffle2(xz_lo, yw_lo, hi);
  const float16 c = shuffle2(xz_hi, yw_hi, lo), d = shuffle2(xz_hi, yw_hi, hi);
  const float16 v[4] = {a, b, c, d};
  store_block(v, g0, n, 4, p);
#else
  vstore4((float4)(x, y, z, w), g0, p);
#endif
}
