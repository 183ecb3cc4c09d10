// Tile rasterizer, backward. One work-group per 16x16 tile, walking the tile's sorted Gaussians back to
// front from each pixel's last contributor and restoring T by division.
// Each work-item owns GSS_PIX consecutive pixels of one tile row (a row segment), held as one floatv
// vector (the host picks GSS_PIX from the device: 16 on a wide-SIMD CPU, 1 on a GPU, see raster.cpp), so
// the work-group is (16 / GSS_PIX) x 16 work-items.
// PoCL has no float atomics, and atomics would make the sums order-dependent, so gradients are reduced
// deterministically in three fixed-order steps: (1) per Gaussian, each work-item sums its GSS_PIX pixels'
// contributions in registers (fixed pairwise tree) and writes one partial per gradient component to local
// memory; (2) per batch of BWD_BATCH Gaussians the work-group sums those partials over its work-items in
// a fixed order, giving one partial per intersection, stored at its emission slot; (3) raster_reduce sums
// each Gaussian's partials, which are contiguous because slots are emitted Gaussian by Gaussian.
// BWD_BATCH comes from the host (device local memory size).

#define NPIX (GSS_TILE * GSS_TILE)
#define NGRAD 9  // v_mean2d x, y; v_conic a, b, c; v_color r, g, b; v_opacity

// Pixel-row vector types (float or, with GSS_FP64, double arithmetic), NX and sigma_cut: cl/common.cl
// (GSS_PIX section). With GSS_FP64 the work-item partials in local memory stay float (the host sizes
// BWD_BATCH for float); the tile and per-Gaussian sums run in double.

__kernel __attribute__((reqd_work_group_size(NX, GSS_TILE, 1))) void raster_bwd(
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
  __local float4 s_xyo[BWD_BATCH];  // mean2d x, y, opacity, sigma cut
  __local float4 s_conic[BWD_BATCH], s_color[BWD_BATCH];
  __local uint s_slot[BWD_BATCH];
  __local float s_contrib[BWD_BATCH * NGRAD * NITEMS];  // [j][k][work-item]
  __local int tile_last;            // furthest sorted position any pixel of the tile composited
  __local int s_taken[BWD_BATCH];   // did any pixel composite batch Gaussian j

  const int lx = get_local_id(0), ly = get_local_id(1), lid = ly * NX + lx;
  const int px0 = get_group_id(0) * GSS_TILE + lx * GSS_PIX, py = get_group_id(1) * GSS_TILE + ly;
  const int tile = get_group_id(1) * tiles_x + get_group_id(0);
  const uint start = tile_ranges[2 * tile], end = tile_ranges[2 * tile + 1];

  float a_T[GSS_PIX], a_r[GSS_PIX], a_g[GSS_PIX], a_b[GSS_PIX], a_va[GSS_PIX];
  int a_last[GSS_PIX];
  int my_last = (int)start - 1;
  for (int l = 0; l < GSS_PIX; ++l) {
    const int px = px0 + l;
    const bool inside = px < width && py < height;
    const int pix = inside ? py * width + px : 0;
    a_T[l] = inside ? T_final[pix] : 1.f;
    a_last[l] = inside ? last_pos[pix] : -1;
    a_r[l] = inside ? v_render[3 * pix] : 0.f;
    a_g[l] = inside ? v_render[3 * pix + 1] : 0.f;
    a_b[l] = inside ? v_render[3 * pix + 2] : 0.f;
    a_va[l] = inside && v_alphas ? v_alphas[pix] : 0.f;
    my_last = max(my_last, a_last[l]);
  }
  const realv T_end = convert_realv(VLOAD(a_T)), vr = convert_realv(VLOAD(a_r)), vg = convert_realv(VLOAD(a_g)),
              vb = convert_realv(VLOAD(a_b));
  const intv last = VLOAD(a_last);
  // Terms of dL/dalpha_k that every Gaussian shares, scaled by T_final / (1 - alpha_k) below.
  const realv v_T_end = convert_realv(VLOAD(a_va)) - (background.x * vr + background.y * vg + background.z * vb);
  const realv fx = convert_realv(px0 + LANES) + 0.5f;
  const real fy = py + 0.5f;
  realv T = T_end;
  realv br = 0.f, bg = 0.f, bb = 0.f;  // sum of c alpha T over the Gaussians behind the current one

  // Gaussians behind every pixel's last contributor get no gradient from this tile: once the tile
  // saturates (often a small fraction of its list) the rest only needs zero partials, no per-pixel work.
  if (lid == 0) tile_last = (int)start - 1;
  barrier(CLK_LOCAL_MEM_FENCE);
  atomic_max(&tile_last, my_last);
  barrier(CLK_LOCAL_MEM_FENCE);
  const uint walk_end = (uint)(tile_last + 1);
  for (uint i = walk_end + lid; i < end; i += NITEMS) {
    __global float* p = partials + (size_t)sorted_slots[i] * NGRAD;
    for (int k = 0; k < NGRAD; ++k) p[k] = 0.f;
  }

  for (uint batch_end = walk_end; batch_end > start;) {
    const uint batch_start = batch_end - min((uint)BWD_BATCH, batch_end - start);
    const int count = (int)(batch_end - batch_start);
    for (int j = lid; j < count; j += NITEMS) {  // j = 0 is the back-most Gaussian of the batch
      const uint slot = sorted_slots[batch_end - 1 - j];
      const uint g = slot_gauss[slot];
      const float o = opacities[g];
      s_taken[j] = 0;
      s_slot[j] = slot;
      s_xyo[j] = (float4)(vload2(g, means2d), o, sigma_cut(o));
      s_conic[j] = (float4)(vload3(g, conics), 0.f);
      s_color[j] = (float4)(vload3(g, colors), 0.f);
    }
    barrier(CLK_LOCAL_MEM_FENCE);
    for (int j = 0; j < count; ++j) {
      const int pos = (int)(batch_end - 1) - j;
      __local float* out = s_contrib + j * NGRAD * NITEMS + lid;
      bool wrote = false;
      const maskv active = convert_maskv((intv)(pos) <= last);  // not behind this pixel's last contributor
      if (ANY(active)) {
        const float4 xyo = s_xyo[j], q = s_conic[j];
        const realv dx = xyo.x - fx;
        const real dy = xyo.y - fy;
        const realv sigma = 0.5f * (q.x * dx * dx + q.z * dy * dy) + q.y * dx * dy;
        const maskv maybe = active & (sigma >= 0.f) & (sigma <= xyo.w);
        if (ANY(maybe)) {
          const realv vis = REXP(-sigma);
          const realv raw = xyo.z * vis;
          const realv alpha = fmin((realv)(R_ALPHA_MAX), raw);
          const maskv take = maybe & (alpha >= R_ALPHA_MIN);
          if (ANY(take)) {
            const realv ra = 1.f / (1.f - alpha);
            T = select(T, T * ra, take);  // T in front of this Gaussian
            const realv fac = select((realv)(0.f), alpha * T, take);
            const float4 color = s_color[j];
            const realv v_a = (color.x * T - br * ra) * vr + (color.y * T - bg * ra) * vg +
                               (color.z * T - bb * ra) * vb + T_end * ra * v_T_end;
            br += color.x * fac;
            bg += color.y * fac;
            bb += color.z * fac;
            // The clamp at 0.999 passes no gradient (torch.clamp_max).
            const maskv pass = take & (raw <= R_ALPHA_MAX);
            const realv v_sigma = select((realv)(0.f), -raw * v_a, pass);
            const realv v_x = v_sigma * (q.x * dx + q.y * dy), v_y = v_sigma * (q.y * dx + q.z * dy);
            out[0 * NITEMS] = HSUM(v_x);
            out[1 * NITEMS] = HSUM(v_y);
            out[2 * NITEMS] = HSUM(0.5f * v_sigma * dx * dx);
            out[3 * NITEMS] = HSUM(v_sigma * dx * dy);
            out[4 * NITEMS] = HSUM(0.5f * v_sigma * dy * dy);
            out[5 * NITEMS] = HSUM(fac * vr);
            out[6 * NITEMS] = HSUM(fac * vg);
            out[7 * NITEMS] = HSUM(fac * vb);
            out[8 * NITEMS] = HSUM(select((realv)(0.f), vis * v_a, pass));
            s_taken[j] = 1;  // every writer stores the same value
            wrote = true;
          }
        }
      }
      if (!wrote)
        for (int k = 0; k < NGRAD; ++k) out[k * NITEMS] = 0.f;
    }
    barrier(CLK_LOCAL_MEM_FENCE);
    // Sum each (Gaussian, component) over the tile's work-items in a fixed order: deterministic. A
    // Gaussian no pixel composited sums to exactly +0, so it is skipped.
    for (int idx = lid; idx < count * NGRAD; idx += NITEMS) {
      real sum = 0.f;
      if (s_taken[idx / NGRAD]) {
        // 16 interleaved partial sums, then a fixed pairwise tree: the same order every run, and SIMD.
        const __local float* row = s_contrib + idx * NITEMS;
        real16 acc = convert_real16(vload16(0, row));
        for (int p = 1; p < NITEMS / 16; ++p) acc += convert_real16(vload16(p, row));
        sum = hsum_r16(acc);
      }
      partials[(size_t)s_slot[idx / NGRAD] * NGRAD + idx % NGRAD] = (float)sum;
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
                            __global float* v_opacities)     // [N]
{
  const uint g = get_global_id(0);
  if (g >= n) return;
  real s[NGRAD] = {0.f, 0.f, 0.f, 0.f, 0.f, 0.f, 0.f, 0.f, 0.f};
  for (uint j = offsets[g]; j < offsets[g + 1]; ++j)
    for (int k = 0; k < NGRAD; ++k) s[k] += partials[(size_t)j * NGRAD + k];
  vstore2((float2)((float)s[0], (float)s[1]), g, v_means2d);
  vstore3((float3)((float)s[2], (float)s[3], (float)s[4]), g, v_conics);
  vstore3((float3)((float)s[5], (float)s[6], (float)s[7]), g, v_colors);
  v_opacities[g] = (float)s[8];
}
