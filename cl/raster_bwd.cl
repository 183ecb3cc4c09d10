// Tile rasterizer, backward. One work-group per 16x16 tile, walking the tile's sorted Gaussians back to
// front from each pixel's last contributor and restoring T by division.
// Each work-item owns GSS_PIX consecutive pixels of one tile row (a row segment), held as one floatv
// vector (the host picks GSS_PIX from the device: 16 on a wide-SIMD CPU, 1 on a GPU, see raster.cpp), so
// the work-group is (16 / GSS_PIX) x 16 work-items.
// PoCL has no float atomics, and atomics would make the sums order-dependent, so gradients are reduced
// deterministically in three fixed-order steps: (1) per Gaussian, each work-item sums its GSS_PIX pixels'
// contributions in registers (fixed pairwise tree, store_row_sums) and writes one partial per gradient
// component to local memory; (2) per batch of BWD_BATCH Gaussians the work-group sums those partials over
// its work-items in a fixed order (sum_items), giving one partial per intersection, stored at its
// emission slot; (3) raster_reduce sums each Gaussian's partials, which are contiguous because slots are
// emitted Gaussian by Gaussian. BWD_BATCH comes from the host (device local memory size). Rows outside
// a Gaussian's band of reachable rows (row_reach, cl/common.cl) skip it, as in the forward.

#define NPIX (GSS_TILE * GSS_TILE)
#define NGRAD 9  // v_mean2d x, y; v_conic a, b, c; v_color r, g, b; v_opacity

// Pixel-row vector types (float or, with GSS_FP64, double arithmetic), NX and sigma_cut: cl/common.cl
// (GSS_PIX section). With GSS_FP64 the work-item partials in local memory stay float (the host sizes
// BWD_BATCH for float); the tile and per-Gaussian sums run in double.

// Stores a row's nine lane sums (the per-item partials of one Gaussian) at out[0..8]. With 16 lanes
// the nine hsum_r16 trees run transposed: each step adds the halves of two or four components at once,
// about 32 vector operations instead of 72, in the same order, so the same bits.
#if GSS_PIX == 16
inline void store_row_sums(__local float* out, realv a0, realv a1, realv a2, realv a3, realv a4, realv a5,
                           realv a6, realv a7, realv a8) {
  // lanes i + i+8: eight lanes per component, two components per vector
  const real16 b01 = (real16)(a0.lo, a1.lo) + (real16)(a0.hi, a1.hi);
  const real16 b23 = (real16)(a2.lo, a3.lo) + (real16)(a2.hi, a3.hi);
  const real16 b45 = (real16)(a4.lo, a5.lo) + (real16)(a4.hi, a5.hi);
  const real16 b67 = (real16)(a6.lo, a7.lo) + (real16)(a6.hi, a7.hi);
  const real8 b8 = a8.lo + a8.hi;
  // i + i+4: four lanes per component
  const real16 c03 = (real16)(b01.s0123, b01.s89ab, b23.s0123, b23.s89ab) +
                     (real16)(b01.s4567, b01.scdef, b23.s4567, b23.scdef);
  const real16 c47 = (real16)(b45.s0123, b45.s89ab, b67.s0123, b67.s89ab) +
                     (real16)(b45.s4567, b45.scdef, b67.s4567, b67.scdef);
  const real4 c8 = b8.lo + b8.hi;
  // i + i+2: two lanes per component; then the last pair
  const real16 d07 = (real16)(c03.s01, c03.s45, c03.s89, c03.scd, c47.s01, c47.s45, c47.s89, c47.scd) +
                     (real16)(c03.s23, c03.s67, c03.sab, c03.sef, c47.s23, c47.s67, c47.sab, c47.sef);
  const real2 d8 = c8.lo + c8.hi;
  vstore8(convert_float8(d07.even + d07.odd), 0, out);
  out[8] = (float)(d8.x + d8.y);
}
#else
inline void store_row_sums(__local float* out, realv a0, realv a1, realv a2, realv a3, realv a4, realv a5,
                           realv a6, realv a7, realv a8) {
  out[0] = HSUM(a0);
  out[1] = HSUM(a1);
  out[2] = HSUM(a2);
  out[3] = HSUM(a3);
  out[4] = HSUM(a4);
  out[5] = HSUM(a5);
  out[6] = HSUM(a6);
  out[7] = HSUM(a7);
  out[8] = HSUM(a8);
}
#endif

// Sums one Gaussian's NGRAD partials over the tile's work-items (rows[item * NGRAD + k]): 16 interleaved
// running sums, then a fixed pairwise tree (hsum_r16's order): the same bits every run.
inline void sum_items(const __local float* rows, real8* head, real* tail) {
  real8 h[16];
  real t[16];
#pragma unroll
  for (int i = 0; i < 16; ++i) {
    h[i] = convert_real8(vload8(0, rows + i * NGRAD));
    t[i] = rows[i * NGRAD + 8];
  }
  for (int p = 1; p < NITEMS / 16; ++p)
#pragma unroll
    for (int i = 0; i < 16; ++i) {
      h[i] += convert_real8(vload8(0, rows + (16 * p + i) * NGRAD));
      t[i] += rows[(16 * p + i) * NGRAD + 8];
    }
  // Fully unrolled, so the tree stays in registers.
#pragma unroll
  for (int i = 0; i < 8; ++i) {
    h[i] += h[i + 8];
    t[i] += t[i + 8];
  }
#pragma unroll
  for (int i = 0; i < 4; ++i) {
    h[i] += h[i + 4];
    t[i] += t[i + 4];
  }
  *head = (h[0] + h[2]) + (h[1] + h[3]);
  *tail = (t[0] + t[2]) + (t[1] + t[3]);
}

__kernel __attribute__((reqd_work_group_size(NX, GSS_TILE, 1))) void raster_bwd(
    const __global uint* tile_ranges,   // [tiles, 2]
    const __global uint* sorted_slots,  // [M]
    const __global uint* slot_gauss,    // [M]
    const __global float* means2d,      // [N, 2]
    const __global float* conics,       // [N, 3]
    const __global float* colors,       // [N, 3]
    const __global float* opacities,    // [N]
    const __global float* cuts,         // [N] the forward's sigma cuts (raster_cuts in raster_fwd.cl)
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
  __local float s_contrib[BWD_BATCH * NITEMS * NGRAD];  // [j][work-item][k]
  __local int tile_last;            // furthest sorted position any pixel of the tile composited
  __local int s_taken[BWD_BATCH];   // did any pixel composite batch Gaussian j

  const int lx = get_local_id(0), ly = get_local_id(1), lid = ly * NX + lx;
  const int px0 = get_group_id(0) * GSS_TILE + lx * GSS_PIX, py = get_group_id(1) * GSS_TILE + ly;
  const int tile = get_group_id(1) * tiles_x + get_group_id(0);
  const float tile_x0 = (float)(get_group_id(0) * GSS_TILE);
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
      s_xyo[j] = (float4)(vload2(g, means2d), o, cuts[g]);
      const float3 conic = vload3(g, conics);
      s_conic[j] = (float4)(conic, row_reach(s_xyo[j].xy, conic, s_xyo[j].w, tile_x0));
      s_color[j] = (float4)(vload3(g, colors), 0.f);
    }
    barrier(CLK_LOCAL_MEM_FENCE);
    for (int j = 0; j < count; ++j) {
      const int pos = (int)(batch_end - 1) - j;
      __local float* out = s_contrib + (j * NITEMS + lid) * NGRAD;
      bool wrote = false;
      const maskv active = convert_maskv((intv)(pos) <= last);  // not behind this pixel's last contributor
      const float4 xyo = s_xyo[j], q = s_conic[j];
      const real dy = xyo.y - fy;
      if (ANY(active) && !(fabs(dy) > q.w)) {  // and some pixel of the row may reach it (row_reach)
        const realv dx = xyo.x - fx;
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
            store_row_sums(out, v_x, v_y, 0.5f * v_sigma * dx * dx, v_sigma * dx * dy, 0.5f * v_sigma * dy * dy,
                           fac * vr, fac * vg, fac * vb, select((realv)(0.f), vis * v_a, pass));
            s_taken[j] = 1;  // every writer stores the same value
            wrote = true;
          }
        }
      }
      if (!wrote)
        for (int k = 0; k < NGRAD; ++k) out[k] = 0.f;
    }
    barrier(CLK_LOCAL_MEM_FENCE);
    // Sum each Gaussian's partials over the tile's work-items in a fixed order (sum_items): deterministic.
    // A Gaussian no pixel composited sums to exactly +0, so it is skipped.
    for (int j = lid; j < count; j += NITEMS) {
      __global float* p = partials + (size_t)s_slot[j] * NGRAD;
      if (s_taken[j]) {
        real8 head;
        real last;
        sum_items(s_contrib + j * NITEMS * NGRAD, &head, &last);
        vstore8(convert_float8(head), 0, p);
        p[8] = (float)last;
      } else {
        vstore8((float8)(0.f), 0, p);
        p[8] = 0.f;
      }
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
