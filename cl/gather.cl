// Row gathers and scatters between the full model and the visible subset (the offloaded modes: only the
// Gaussians a view sees travel to and live on the device during a step).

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
