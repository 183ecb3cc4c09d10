// Row gathers and scatters between the full model and the visible subset (the offloaded modes: only the
// Gaussians a view sees travel to and live on the device during a step).

#include "projection_math.cl"

// compact_ids: one work-item per Gaussian; the visible ones write their id at their scanned position,
// so ids come out ascending (the subset keeps the model's order, hence the same depth-sort ties).
__kernel void compact_ids(const __global uint* flags,    // [N] 0/1
                          const __global uint* offsets,  // [N + 1] exclusive scan of flags
                          const uint n,
                          __global uint* ids)            // [M]
{
  const uint g = get_global_id(0);
  if (g >= n) return;
  if (flags[g]) ids[offsets[g]] = g;
}

// gather_rows: one work-item per output row: dst[j, :] = src[ids[j], :].
__kernel void gather_rows(const __global uint* src,  // [N, width] (any 32-bit type: copied as bits)
                          const __global uint* ids,   // [M]
                          const uint m, const uint width,
                          __global uint* dst)        // [M, width]
{
  const uint j = get_global_id(0);
  if (j >= m) return;
  const __global uint* s = src + (size_t)ids[j] * width;
  __global uint* d = dst + (size_t)j * width;
  for (uint k = 0; k < width; ++k) d[k] = s[k];
}

// slot_map: one work-item per Gaussian: slot[g] = j where ids[j] = g, else -1 (the inverse of compact_ids,
// from the same flags and scanned offsets).
__kernel void slot_map(const __global uint* flags,    // [N] 0/1
                       const __global uint* offsets,  // [N + 1] exclusive scan of flags
                       const uint n,
                       __global int* slot)            // [N]
{
  const uint g = get_global_id(0);
  if (g >= n) return;
  slot[g] = flags[g] ? (int)offsets[g] : -1;
}

// scatter_add_rows: one work-item per source row: dst[rows[j], :] += src[j, :]. The destination rows of
// one call are distinct, so no two work-items touch the same row and the sums do not depend on timing.
__kernel void scatter_add_rows(const __global float* src,   // [M, width]
                               const __global uint* rows,   // [M] distinct rows of dst
                               const uint m, const uint width,
                               __global float* dst)         // [R, width] in/out
{
  const uint j = get_global_id(0);
  if (j >= m) return;
  const __global float* s = src + (size_t)j * width;
  __global float* d = dst + (size_t)rows[j] * width;
  for (uint k = 0; k < width; ++k) d[k] += s[k];
}

// Visibility only (device-side culling for the offloaded modes): flags[g] = 1 exactly where project_fwd
// gives non-zero radii, from the geometry alone, and (rendering a view in parts) where the radius box also
// meets window = (x0, y0, x1, y1), the rule of window_clip (window.cl). One work-item per GSS_LANES
// Gaussians (cl/lanes.cl).
__kernel void project_visible(const __global float* means,       // [N, 3]
                              const __global float* quats,       // [N, 4]
                              const __global float* log_scales,  // [N, 3]
                              const uint n, const float16 viewmat, const float4 intrin, const int width,
                              const int height, const float eps2d, const float near_plane, const float far_plane,
                              const int4 window,
                              __global uint* flags)              // [N]
{
  const uint g = get_global_id(0) * GSS_LANES;
  if (g >= n) return;
  const GaussianLanes gs = load_gaussians(means, quats, log_scales, g, n);
  const Projected o = project_lanes(gs, viewmat, intrin, width, height, eps2d);
  lanef mx, my;
  lanei rx, ry;
  screen_box(&o, intrin, width, height, near_plane, far_plane, &mx, &my, &rx, &ry);
  const lanei meets = box_meets_window(mx, my, rx, ry, window);
  store_rows1(as_lanef(select((lanei)(0), (lanei)(1), meets)), g, n, (__global float*)flags);
}
