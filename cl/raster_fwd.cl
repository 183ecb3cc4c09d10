// Tile rasterizer, forward (DESIGN.md §4, gsplat's rasterize_to_pixels): one work-group per 16x16 tile,
// one work-item per pixel. The tile's depth-sorted Gaussians are staged through local memory in batches
// of 256; each pixel composites front to back, sigma = 0.5 (a dx^2 + c dy^2) + b dx dy,
// alpha = min(0.999, o e^-sigma), skipping sigma < 0 or alpha < 1/255, and stops before the Gaussian
// that would bring T to 1e-4 or below. The inner loop is branch-free (predicated) so the CPU compiler
// can vectorize it across pixels. Stores T_final and the sorted position of the last contributor.

#define BATCH (GSS_TILE * GSS_TILE)

__kernel __attribute__((reqd_work_group_size(GSS_TILE, GSS_TILE, 1))) void raster_fwd(
    const __global uint* tile_ranges,   // [tiles, 2] [start, end) into the sorted intersections
    const __global uint* sorted_slots,  // [M] emission slot per sorted intersection
    const __global uint* slot_gauss,    // [M] Gaussian per emission slot
    const __global float* means2d,      // [N, 2]
    const __global float* conics,       // [N, 3]
    const __global float* colors,       // [N, 3]
    const __global float* opacities,    // [N]
    const float4 background, const int width, const int height, const int tiles_x,
    __global float* render,     // [H, W, 3]
    __global float* alphas,     // [H, W] 1 - T_final
    __global float* T_final,    // [H, W]
    __global int* last_pos)     // [H, W] sorted position of the last contributor, -1 if none
{
  __local float4 s_xyo[BATCH];    // mean2d x, y, opacity, unused
  __local float4 s_conic[BATCH];  // a, b, c, unused
  __local float4 s_color[BATCH];
  __local int n_done;

  const int lx = get_local_id(0), ly = get_local_id(1), lid = ly * GSS_TILE + lx;
  const int px = get_group_id(0) * GSS_TILE + lx, py = get_group_id(1) * GSS_TILE + ly;
  const int tile = get_group_id(1) * tiles_x + get_group_id(0);
  const bool inside = px < width && py < height;
  const float fx = px + 0.5f, fy = py + 0.5f;
  const uint start = tile_ranges[2 * tile], end = tile_ranges[2 * tile + 1];

  float T = 1.f;
  float3 c = (float3)(0.f);
  int last = -1;
  bool done = !inside;
  for (uint batch = start; batch < end; batch += BATCH) {
    // The whole tile stops when every pixel is done (T saturated or outside the image).
    if (lid == 0) n_done = 0;
    barrier(CLK_LOCAL_MEM_FENCE);
    if (done) atomic_inc(&n_done);
    barrier(CLK_LOCAL_MEM_FENCE);
    if (n_done == BATCH) break;
    const uint i = batch + lid;
    if (i < end) {
      const uint g = slot_gauss[sorted_slots[i]];
      s_xyo[lid] = (float4)(vload2(g, means2d), opacities[g], 0.f);
      s_conic[lid] = (float4)(vload3(g, conics), 0.f);
      s_color[lid] = (float4)(vload3(g, colors), 0.f);
    }
    barrier(CLK_LOCAL_MEM_FENCE);
    const int count = min((uint)BATCH, end - batch);
    for (int j = 0; j < count && !done; ++j) {
      const float4 xyo = s_xyo[j], q = s_conic[j];
      const float dx = xyo.x - fx, dy = xyo.y - fy;
      const float sigma = 0.5f * (q.x * dx * dx + q.z * dy * dy) + q.y * dx * dy;
      const float alpha = fmin(GSS_ALPHA_MAX, xyo.z * exp(-sigma));
      const float next_T = T * (1.f - alpha);
      const bool take = !done && sigma >= 0.f && alpha >= GSS_ALPHA_MIN;
      const bool stop = take && next_T <= GSS_T_MIN;
      done = done || stop;
      if (take && !stop) {
        c += s_color[j].xyz * (alpha * T);
        T = next_T;
        last = (int)(batch + j);
      }
    }
    barrier(CLK_LOCAL_MEM_FENCE);
  }
  if (!inside) return;
  const int pix = py * width + px;
  vstore3(c + T * background.xyz, pix, render);
  alphas[pix] = 1.f - T;
  T_final[pix] = T;
  last_pos[pix] = last;
}
