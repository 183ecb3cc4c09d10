// Tile rasterizer, backward. One work-group per 16x16 tile, one work-item per pixel, walking the tile's
// sorted Gaussians back to front from each pixel's last contributor and restoring T by division.
// PoCL has no float atomics, and atomics would make the sums order-dependent, so gradients are reduced
// deterministically in two steps: (1) per batch of BWD_BATCH Gaussians every pixel writes its
// contribution to local memory and the work-group sums them over the tile's pixels in a fixed order,
// giving one partial per intersection, stored at its emission slot; (2) raster_reduce sums each
// Gaussian's partials, which are contiguous because slots are emitted Gaussian by Gaussian.
// BWD_BATCH comes from the host (device local memory size).

#define NPIX (GSS_TILE * GSS_TILE)
#define NGRAD 10  // v_mean2d x, y; v_conic a, b, c; v_color r, g, b; v_opacity; |v_mean2d| per pixel

__kernel __attribute__((reqd_work_group_size(GSS_TILE, GSS_TILE, 1))) void raster_bwd(
    const __global uint* tile_ranges,   // [tiles, 2]
    const __global uint* sorted_slots,  // [M]
    const __global uint* slot_gauss,    // [M]
    const __global float* means2d,      // [N, 2]
    const __global float* conics,       // [N, 3]
    const __global float* colors,       // [N, 3]
    const __global float* opacities,    // [N]
    const float4 background, const int width, const int height, const int tiles_x,
    const __global float* T_final,      // [H, W] forward output
    const __global int* last_pos,       // [H, W] forward output
    const __global float* v_render,     // [H, W, 3]
    const __global float* v_alphas,     // [H, W] or null
    __global float* partials)           // [M, NGRAD] per emission slot
{
  __local float4 s_xyo[BWD_BATCH], s_conic[BWD_BATCH], s_color[BWD_BATCH];
  __local uint s_slot[BWD_BATCH];
  __local float s_contrib[BWD_BATCH * NGRAD * NPIX];  // [j][k][pixel]
  __local int n_contributing;
  __local int tile_last;            // furthest sorted position any pixel of the tile composited
  __local int s_taken[BWD_BATCH];   // did any pixel composite batch Gaussian j

  const int lx = get_local_id(0), ly = get_local_id(1), lid = ly * GSS_TILE + lx;
  const int px = get_group_id(0) * GSS_TILE + lx, py = get_group_id(1) * GSS_TILE + ly;
  const int tile = get_group_id(1) * tiles_x + get_group_id(0);
  const bool inside = px < width && py < height;
  const int pix = inside ? py * width + px : 0;
  const float fx = px + 0.5f, fy = py + 0.5f;
  const uint start = tile_ranges[2 * tile], end = tile_ranges[2 * tile + 1];

  const float T_end = inside ? T_final[pix] : 1.f;
  const int last = inside ? last_pos[pix] : -1;
  const float3 v_out = inside ? vload3(pix, v_render) : (float3)(0.f);
  const float v_alpha_out = inside && v_alphas ? v_alphas[pix] : 0.f;
  // Terms of dL/dalpha_k that every Gaussian shares, scaled by T_final / (1 - alpha_k) below.
  const float v_T_end = v_alpha_out - dot(background.xyz, v_out);
  float T = T_end;
  float3 behind = (float3)(0.f);  // sum of c alpha T over the Gaussians behind the current one

  // Gaussians behind every pixel's last contributor get no gradient from this tile: once the tile
  // saturates (often a small fraction of its list) the rest only needs zero partials, no per-pixel work.
  if (lid == 0) tile_last = (int)start - 1;
  barrier(CLK_LOCAL_MEM_FENCE);
  atomic_max(&tile_last, last);
  barrier(CLK_LOCAL_MEM_FENCE);
  const uint walk_end = (uint)(tile_last + 1);
  for (uint i = walk_end + lid; i < end; i += NPIX) {
    __global float* p = partials + (size_t)sorted_slots[i] * NGRAD;
    for (int k = 0; k < NGRAD; ++k) p[k] = 0.f;
  }

  for (uint batch_end = walk_end; batch_end > start;) {
    const uint batch_start = batch_end - min((uint)BWD_BATCH, batch_end - start);
    const int count = (int)(batch_end - batch_start);
    if (lid == 0) n_contributing = 0;
    if (lid < count) s_taken[lid] = 0;
    if (lid < count) {  // j = 0 is the back-most Gaussian of the batch
      const uint slot = sorted_slots[batch_end - 1 - lid];
      const uint g = slot_gauss[slot];
      s_slot[lid] = slot;
      s_xyo[lid] = (float4)(vload2(g, means2d), opacities[g], 0.f);
      s_conic[lid] = (float4)(vload3(g, conics), 0.f);
      s_color[lid] = (float4)(vload3(g, colors), 0.f);
    }
    barrier(CLK_LOCAL_MEM_FENCE);
    int contributed = 0;
    for (int j = 0; j < count; ++j) {
      const int pos = (int)(batch_end - 1) - j;
      if (pos > last) {  // behind this pixel's last contributor: nothing to compute
        for (int k = 0; k < NGRAD; ++k) s_contrib[(j * NGRAD + k) * NPIX + lid] = 0.f;
        continue;
      }
      const float4 xyo = s_xyo[j], q = s_conic[j];
      const float dx = xyo.x - fx, dy = xyo.y - fy;
      const float sigma = 0.5f * (q.x * dx * dx + q.z * dy * dy) + q.y * dx * dy;
      const float vis = exp(-sigma);
      const float raw = xyo.z * vis;
      const float alpha = fmin(GSS_ALPHA_MAX, raw);
      const bool take = pos <= last && sigma >= 0.f && alpha >= GSS_ALPHA_MIN;
      float g[NGRAD] = {0.f, 0.f, 0.f, 0.f, 0.f, 0.f, 0.f, 0.f, 0.f, 0.f};
      if (take) {
        const float ra = 1.f / (1.f - alpha);
        T *= ra;  // T in front of this Gaussian
        const float fac = alpha * T;
        const float3 color = s_color[j].xyz;
        float v_a = dot(color * T - behind * ra, v_out) + T_end * ra * v_T_end;
        behind += color * fac;
        // The clamp at 0.999 passes no gradient (torch.clamp_max).
        const float v_sigma = raw > GSS_ALPHA_MAX ? 0.f : -raw * v_a;
        const float v_x = v_sigma * (q.x * dx + q.y * dy), v_y = v_sigma * (q.y * dx + q.z * dy);
        g[0] = v_x;
        g[1] = v_y;
        g[2] = 0.5f * v_sigma * dx * dx;
        g[3] = v_sigma * dx * dy;
        g[4] = 0.5f * v_sigma * dy * dy;
        g[5] = fac * v_out.x;
        g[6] = fac * v_out.y;
        g[7] = fac * v_out.z;
        g[8] = raw > GSS_ALPHA_MAX ? 0.f : vis * v_a;
        g[9] = sqrt(v_x * v_x + v_y * v_y);
        contributed = 1;
        s_taken[j] = 1;  // every writer stores the same value
      }
      for (int k = 0; k < NGRAD; ++k) s_contrib[(j * NGRAD + k) * NPIX + lid] = g[k];
    }
    if (contributed) atomic_inc(&n_contributing);
    barrier(CLK_LOCAL_MEM_FENCE);
    // Sum each (Gaussian, component) over the tile's pixels in pixel order: deterministic. A Gaussian
    // no pixel composited sums to exactly +0, so it is skipped.
    const bool any = n_contributing > 0;
    for (int idx = lid; idx < count * NGRAD; idx += NPIX) {
      float sum = 0.f;
      if (any && s_taken[idx / NGRAD]) {
        // 16 interleaved partial sums, then a fixed pairwise tree: the same order every run, and SIMD.
        const __local float* row = s_contrib + idx * NPIX;
        float16 acc = vload16(0, row);
        for (int p = 1; p < NPIX / 16; ++p) acc += vload16(p, row);
        const float8 s8 = acc.lo + acc.hi;
        const float4 s4 = s8.lo + s8.hi;
        const float2 s2 = s4.lo + s4.hi;
        sum = s2.x + s2.y;
      }
      partials[(size_t)s_slot[idx / NGRAD] * NGRAD + idx % NGRAD] = sum;
    }
    barrier(CLK_LOCAL_MEM_FENCE);
    batch_end = batch_start;
  }
}

// Sums each Gaussian's per-intersection partials (contiguous slots). One work-item per Gaussian.
__kernel void raster_reduce(const __global uint* offsets,    // [N + 1]
                            const __global float* partials,  // [M, NGRAD]
                            const uint n,
                            __global float* v_means2d,       // [N, 2]
                            __global float* v_conics,        // [N, 3]
                            __global float* v_colors,        // [N, 3]
                            __global float* v_opacities,     // [N]
                            __global float* v_means2d_abs)   // [N]
{
  const uint g = get_global_id(0);
  if (g >= n) return;
  float s[NGRAD] = {0.f, 0.f, 0.f, 0.f, 0.f, 0.f, 0.f, 0.f, 0.f, 0.f};
  for (uint j = offsets[g]; j < offsets[g + 1]; ++j)
    for (int k = 0; k < NGRAD; ++k) s[k] += partials[(size_t)j * NGRAD + k];
  vstore2((float2)(s[0], s[1]), g, v_means2d);
  vstore3((float3)(s[2], s[3], s[4]), g, v_conics);
  vstore3((float3)(s[5], s[6], s[7]), g, v_colors);
  v_opacities[g] = s[8];
  v_means2d_abs[g] = s[9];
}
