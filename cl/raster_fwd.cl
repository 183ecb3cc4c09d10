// Tile rasterizer, forward (gsplat's rasterize_to_pixels): one work-group per 16x16 tile.
// Each work-item owns GSS_PIX consecutive pixels of one tile row, held as one realv vector (the host
// picks GSS_PIX from the device: 16 on a wide-SIMD CPU, 1 on a GPU, see raster.cpp), so the work-group
// is (16 / GSS_PIX) x 16 work-items. The tile's depth-sorted Gaussians are staged through local memory in
// batches of 256; each pixel composites front to back, sigma = 0.5 (a dx^2 + c dy^2) + b dx dy,
// alpha = min(0.999, o e^-sigma), skipping sigma < 0 or alpha < 1/255, and stops before the Gaussian
// that would bring T to 1e-4 or below. A row segment skips a Gaussian without computing exp when no
// pixel of it can reach alpha 1/255 (sigma above a per-Gaussian cut with margin: the same decisions),
// and without any vector math when the row lies outside the band of rows the Gaussian can reach in the
// tile (row_reach in cl/common.cl, staged with the Gaussian).
// Stores T_final and the sorted position of the last contributor.

#define BATCH (GSS_TILE * GSS_TILE)
// Pixel-row vector types (float or, with GSS_FP64, double arithmetic), NX and sigma_cut: cl/common.cl
// (GSS_PIX section).

// raster_cuts: one work-item per Gaussian: its sigma cut (a log), once, for raster_fwd and raster_bwd,
// which stage it with each of its tile intersections; 0 for a Gaussian without one (never read).
__kernel void raster_cuts(const __global float* opacities,  // [N]
                          const __global uint* offsets,     // [N + 1] the binning's scanned tile counts
                          const uint n,
                          __global float* cuts)             // [N]
{
  const uint g = get_global_id(0);
  if (g >= n) return;
  cuts[g] = offsets[g + 1] > offsets[g] ? sigma_cut(opacities[g]) : 0.f;
}

__kernel __attribute__((reqd_work_group_size(NX, GSS_TILE, 1))) void raster_fwd(
    const __global uint* tile_ranges,   // [tiles, 2] [start, end) into the sorted intersections
    const __global uint* sorted_slots,  // [M] emission slot per sorted intersection
    const __global uint* slot_gauss,    // [M] Gaussian per emission slot
    const __global float* means2d,      // [N, 2]
    const __global float* conics,       // [N, 3]
    const __global float* colors,       // [N, 3]
    const __global float* opacities,    // [N]
    const __global float* cuts,         // [N] sigma_cut of each binned Gaussian's opacity (raster_cuts)
    const float4 background, const int width, const int height, const int tiles_x,
    __global float* render,     // [H, W, 3]
    __global float* alphas,     // [H, W] 1 - T_final
    __global float* T_final,    // [H, W]
    __global int* last_pos)     // [H, W] sorted position of the last contributor, -1 if none
{
  __local float4 s_xyo[BATCH];    // mean2d x, y, opacity, sigma cut
  __local float4 s_conic[BATCH];  // a, b, c, row_reach
  __local float4 s_color[BATCH];
  __local int n_done;

  const int lx = get_local_id(0), ly = get_local_id(1), lid = ly * NX + lx;
  const int px0 = get_group_id(0) * GSS_TILE + lx * GSS_PIX, py = get_group_id(1) * GSS_TILE + ly;
  const int tile = get_group_id(1) * tiles_x + get_group_id(0);
  const float tile_x0 = (float)(get_group_id(0) * GSS_TILE);
  const intv pxv = px0 + LANES;
  const realv fx = convert_realv(pxv) + 0.5f;
  const real fy = py + 0.5f;
  const uint start = tile_ranges[2 * tile], end = tile_ranges[2 * tile + 1];

  realv T = 1.f, cr = 0.f, cg = 0.f, cb = 0.f;
  intv last = -1;
  maskv done = convert_maskv((pxv >= width) | ((intv)(py) >= height));  // outside the image
  for (uint batch = start; batch < end; batch += BATCH) {
    // The whole tile stops when every pixel is done (T saturated or outside the image).
    if (lid == 0) n_done = 0;
    barrier(CLK_LOCAL_MEM_FENCE);
    if (!ANY(done == 0)) atomic_inc(&n_done);
    barrier(CLK_LOCAL_MEM_FENCE);
    if (n_done == NITEMS) break;
    const int count = min((uint)BATCH, end - batch);
    for (int j = lid; j < count; j += NITEMS) {
      const uint g = slot_gauss[sorted_slots[batch + j]];
      const float o = opacities[g];
      s_xyo[j] = (float4)(vload2(g, means2d), o, cuts[g]);
      const float3 conic = vload3(g, conics);
      s_conic[j] = (float4)(conic, row_reach(s_xyo[j].xy, conic, s_xyo[j].w, tile_x0));
      s_color[j] = (float4)(vload3(g, colors), 0.f);
    }
    barrier(CLK_LOCAL_MEM_FENCE);
    for (int j = 0; j < count && ANY(done == 0); ++j) {
      const float4 xyo = s_xyo[j], q = s_conic[j];
      const real dy = xyo.y - fy;
      if (fabs(dy) > q.w) continue;  // no pixel of this row reaches the Gaussian's cut (row_reach)
      const realv dx = xyo.x - fx;
      const realv sigma = 0.5f * (q.x * dx * dx + q.z * dy * dy) + q.y * dx * dy;
      const maskv maybe = (done == 0) & (sigma >= 0.f) & (sigma <= xyo.w);
      if (!ANY(maybe)) continue;
      const realv alpha = fmin((realv)(R_ALPHA_MAX), xyo.z * REXP(-sigma));
      const realv next_T = T * (1.f - alpha);
      const maskv take = maybe & (alpha >= R_ALPHA_MIN);
      const maskv stop = take & (next_T <= R_T_MIN);
      done = done | stop;
      const maskv use = take & (stop == 0);
      const float4 color = s_color[j];
      const realv w = alpha * T;
      cr = select(cr, cr + color.x * w, use);
      cg = select(cg, cg + color.y * w, use);
      cb = select(cb, cb + color.z * w, use);
      T = select(T, next_T, use);
      last = select(last, (intv)(batch + j), convert_intv(use));
    }
    barrier(CLK_LOCAL_MEM_FENCE);
  }
  float a_T[GSS_PIX], a_r[GSS_PIX], a_g[GSS_PIX], a_b[GSS_PIX];
  int a_last[GSS_PIX];
  VSTORE(convert_floatv(T), a_T);
  VSTORE(convert_floatv(cr + T * background.x), a_r);
  VSTORE(convert_floatv(cg + T * background.y), a_g);
  VSTORE(convert_floatv(cb + T * background.z), a_b);
  VSTORE(last, a_last);
  if (py >= height) return;
  for (int l = 0; l < GSS_PIX; ++l) {
    const int px = px0 + l;
    if (px >= width) break;
    const int pix = py * width + px;
    render[3 * pix] = a_r[l];
    render[3 * pix + 1] = a_g[l];
    render[3 * pix + 2] = a_b[l];
    alphas[pix] = 1.f - a_T[l];
    T_final[pix] = a_T[l];
    last_pos[pix] = a_last[l];
  }
}
