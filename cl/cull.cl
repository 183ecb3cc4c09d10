// The spatial index of the indexed cull (host side and the conservativeness argument: lib/render/cull_index.cpp,
// docs/offload.md "Culling from a spatial index"). Cells are runs of `cell_size` consecutive entries of a
// Morton-order permutation of the Gaussians; each cell keeps the box of its means and the largest scale.

// Bit tests instead of isfinite/isnan: -cl-fast-relaxed-math may assume finite values and fold those away.
inline bool finite_bits(float x) { return (as_uint(x) & 0x7f800000u) != 0x7f800000u; }
inline bool nan_bits(float x) { return (as_uint(x) & 0x7fffffffu) > 0x7f800000u; }

// Means this large could overflow the cell test's float arithmetic: their cell always passes instead.
#define GSS_CULL_HUGE 1e30f

// cull_refit: one work-item per cell. lo = (min mean, largest scale), hi = (max mean, always): only
// Gaussians with finite means enter the box (project_one gives a non-finite depth for the others, which
// visible_radii rejects); the scale is GSS_EXP of each log-scale, as project_one computes it. A cell with a
// huge or infinite value gets always = 1 (it passes every view); an empty cell lo > hi (it passes none).
__kernel void cull_refit(const __global float* means,       // [N, 3]
                         const __global float* log_scales,  // [N, 3]
                         const __global uint* perm,         // [N]
                         const uint n, const uint cell_size, const uint cell_count,
                         __global float4* lo,               // [cells]
                         __global float4* hi)               // [cells]
{
  const uint c = get_global_id(0);
  if (c >= cell_count) return;
  const uint begin = c * cell_size, end = min(begin + cell_size, n);
  float3 a = (float3)(INFINITY), b = (float3)(-INFINITY);
  float s = 0.f, always = 0.f;
  for (uint i = begin; i < end; ++i) {
    const uint g = perm[i];
    const float3 m = vload3(g, means);
    if (!finite_bits(m.x) || !finite_bits(m.y) || !finite_bits(m.z)) continue;
    if (fabs(m.x) > GSS_CULL_HUGE || fabs(m.y) > GSS_CULL_HUGE || fabs(m.z) > GSS_CULL_HUGE) always = 1.f;
    a = fmin(a, m);
    b = fmax(b, m);
    const float3 e = GSS_EXP(vload3(g, log_scales));
    const float se = fmax(e.x, fmax(e.y, e.z));
    if (nan_bits(e.x) || nan_bits(e.y) || nan_bits(e.z)) continue;  // a NaN scale gives NaN radii: never visible
    if (!finite_bits(se) || se > GSS_CULL_HUGE) always = 1.f;
    else s = fmax(s, se);
  }
  lo[c] = (float4)(a, s);
  hi[c] = (float4)(b, always);
}

// One side of the view: P = (n.x, n.y, n.z, k, offset, K, 0, 0) with n the world-space normal, k the
// coefficient of the cell's largest scale and K the magnitude factor of the rounding margin. The largest
// value over the cell's box of n . (m - C) + offset + k S, plus the margin, must be positive.
inline bool side_meets(float8 P, float3 dc, float3 h, float mag, float S) {
  const float3 nrm = P.s012;
  const float v = dot(nrm, dc) + dot(fabs(nrm), h) + P.s3 * S + P.s4;
  const float margin = 1e-5f * (P.s5 * mag + P.s3 * S + fabs(P.s4));
  return v + margin > 0.f;
}

// cull_cells: one work-item per cell: flags[c] = 1 when the cell may hold a Gaussian the view sees.
__kernel void cull_cells(const __global float4* lo, const __global float4* hi, const uint cell_count,
                         const float4 centre,  // camera centre C in world coordinates
                         const float16 sides_a, const float16 sides_b, const float16 sides_c,  // 6 sides
                         __global uint* flags)  // [cells]
{
  const uint c = get_global_id(0);
  if (c >= cell_count) return;
  const float4 l = lo[c], u = hi[c];
  if (u.w > 0.5f) {
    flags[c] = 1u;
    return;
  }
  if (!(l.x <= u.x && l.y <= u.y && l.z <= u.z)) {  // no finite mean in the cell
    flags[c] = 0u;
    return;
  }
  const float3 mid = 0.5f * (l.xyz + u.xyz), h = 0.5f * (u.xyz - l.xyz);
  const float3 dc = mid - centre.xyz;
  const float3 am = fabs(mid) + fabs(centre.xyz) + fabs(dc) + h;
  const float mag = am.x + am.y + am.z;
  const float S = l.w;
  const bool meets = side_meets(sides_a.lo, dc, h, mag, S) && side_meets(sides_a.hi, dc, h, mag, S) &&
                     side_meets(sides_b.lo, dc, h, mag, S) && side_meets(sides_b.hi, dc, h, mag, S) &&
                     side_meets(sides_c.lo, dc, h, mag, S) && side_meets(sides_c.hi, dc, h, mag, S);
  flags[c] = meets ? 1u : 0u;
}

// cull_word_counts: one work-item per 32-bit word of the visibility bitmap: its set bits.
__kernel void cull_word_counts(const __global uint* bits, const uint words, __global uint* counts) {
  const uint w = get_global_id(0);
  if (w >= words) return;
  counts[w] = popcount(bits[w]);
}

// cull_emit: one work-item per word: its Gaussians, ascending, at the word's scanned offset, and their
// slots (the slot map is -1 before).
__kernel void cull_emit(const __global uint* bits, const __global uint* offsets, const uint words,
                        __global uint* ids,   // [M]
                        __global int* slots)  // [N] in/out
{
  const uint w = get_global_id(0);
  if (w >= words) return;
  uint word = bits[w];
  uint j = offsets[w];
  for (uint b = 0; word != 0u; ++b, word >>= 1)
    if (word & 1u) {
      const uint g = w * 32u + b;
      ids[j] = g;
      slots[g] = (int)j;
      ++j;
    }
}
