// Tile binning (host: lib/render/bin.cpp): count the 16x16 tiles each Gaussian's radius box touches
// (optionally only those where it can reach alpha >= 1/255, see tile_reaches_alpha_min),
// emit one (tile id << 32 | depth bits) key per (tile, Gaussian) at the Gaussian's scanned offset, and,
// after the keys are sorted, find each tile's [start, end) range of intersections.

// floor((a - b) / GSS_TILE) and ceil((a + b) / GSS_TILE) as if computed exactly (the float64 reference
// does, on the same float32 inputs). The float sum s = fl(a +- b) is off by an exact residual e (TwoSum);
// dividing by the tile size is exact, and because multiples of the tile size are floats, floor/ceil of s
// can only be wrong when s itself is such a multiple and e pushes the exact value across it.
float two_sum_error(float a, float b, float s) {
  const float bb = s - a;
  return (a - (s - bb)) + (b - bb);
}

float exact_floor_tile(float a, float b) {  // floor((a - b) / T)
  const float s = a - b;
  const float e = two_sum_error(a, -b, s);
  const float q = s / (float)GSS_TILE;
  const float f = floor(q);
  return (f == q && e < 0.f) ? f - 1.f : f;
}

float exact_ceil_tile(float a, float b) {  // ceil((a + b) / T)
  const float s = a + b;
  const float e = two_sum_error(a, b, s);
  const float q = s / (float)GSS_TILE;
  const float c = ceil(q);
  return (c == q && e > 0.f) ? c + 1.f : c;
}

// The tile rectangle [lo, hi) of one Gaussian, clamped to the grid; empty when culled. fmin/fmax also
// map a NaN mean to an empty rectangle.
void tile_rect(float2 mean, int2 radius, int tiles_x, int tiles_y, int2* lo, int2* hi) {
  if (radius.x <= 0 || radius.y <= 0) {
    *lo = (int2)(0, 0);
    *hi = (int2)(0, 0);
    return;
  }
  const float rx = (float)radius.x, ry = (float)radius.y;
  const float tx = (float)tiles_x, ty = (float)tiles_y;
  *lo = (int2)((int)fmin(fmax(exact_floor_tile(mean.x, rx), 0.f), tx),
               (int)fmin(fmax(exact_floor_tile(mean.y, ry), 0.f), ty));
  *hi = (int2)((int)fmin(fmax(exact_ceil_tile(mean.x, rx), 0.f), tx),
               (int)fmin(fmax(exact_ceil_tile(mean.y, ry), 0.f), ty));
}

// Tight culling (cull_tiles != 0): a tile of the radius box is kept only if some pixel centre in it can
// reach alpha >= 1/255, i.e. o e^-sigma >= 1/255 with sigma minimised over the tile's pixel centres. The
// rasterizer skips every (pixel, Gaussian) pair below 1/255, so dropping such tiles changes no pixel and
// no gradient; it only saves the pairs. sigma is convex, so its minimum over the rectangle is 0 when the
// mean is inside, else on one of the four edges, where it is a 1D quadratic minimised in closed form.
// The margin absorbs float rounding in the per-pixel sigma (its terms are O(10) where alpha matters).
#define GSS_CULL_SIGMA_MARGIN 0.01f

float edge_min_sigma(float3 q, float d_fixed, float lo, float hi, int fixed_is_x) {
  // sigma(dx, dy) = 0.5 (a dx^2 + c dy^2) + b dx dy with one coordinate fixed, the other in [lo, hi]
  const float a = fixed_is_x ? q.x : q.z, c = fixed_is_x ? q.z : q.x;
  const float t = clamp(-q.y * d_fixed / c, lo, hi);
  return 0.5f * (a * d_fixed * d_fixed + c * t * t) + q.y * d_fixed * t;
}

// The largest sigma at which a Gaussian of this opacity still reaches 1/255, with the margin: computed once
// per Gaussian (a log), not per tile.
float alpha_min_sigma(float opacity) { return log(255.f * opacity) + GSS_CULL_SIGMA_MARGIN; }

bool tile_reaches_alpha_min(float2 mean, float3 conic, float sigma_max, int tx, int ty) {
  if (!(sigma_max >= 0.f)) return false;  // o < 1/255 (or NaN): no pixel anywhere
  // d = mean - pixel centre over the centres x0 + 0.5 .. x0 + 15.5
  const float x0 = tx * GSS_TILE + 0.5f, x1 = x0 + (GSS_TILE - 1);
  const float y0 = ty * GSS_TILE + 0.5f, y1 = y0 + (GSS_TILE - 1);
  if (mean.x >= x0 && mean.x <= x1 && mean.y >= y0 && mean.y <= y1) return true;
  const float dx_lo = mean.x - x1, dx_hi = mean.x - x0, dy_lo = mean.y - y1, dy_hi = mean.y - y0;
  float m = edge_min_sigma(conic, dx_lo, dy_lo, dy_hi, 1);
  m = fmin(m, edge_min_sigma(conic, dx_hi, dy_lo, dy_hi, 1));
  m = fmin(m, edge_min_sigma(conic, dy_lo, dx_lo, dx_hi, 0));
  m = fmin(m, edge_min_sigma(conic, dy_hi, dx_lo, dx_hi, 0));
  return m <= sigma_max;
}

// With tight culling, a radius box of at most 32 tiles keeps its tile decisions as a mask, bit
// (ty - lo.y) * width + (tx - lo.x), so bin_emit does not test its tiles again.
#define GSS_MASKED_TILES 32

// bin_count_tiles: one work-item per Gaussian.
__kernel void bin_count_tiles(__global const float2* means2d,  // [N]
                              __global const int2* radii,      // [N]
                              __global const float* conics,    // [N, 3] (read when cull_tiles)
                              __global const float* opacities, // [N] (read when cull_tiles)
                              const uint n,
                              const int tiles_x,
                              const int tiles_y,
                              const int cull_tiles,
                              __global uint* tile_counts,      // [N]
                              __global uint* tile_masks) {     // [N] (written when cull_tiles, small boxes)
  const uint g = get_global_id(0);
  if (g >= n) return;
  int2 lo, hi;
  const float2 mean = means2d[g];
  tile_rect(mean, radii[g], tiles_x, tiles_y, &lo, &hi);
  uint count = (uint)(max(hi.x - lo.x, 0) * max(hi.y - lo.y, 0));
  if (cull_tiles && count > 0) {
    const float3 conic = vload3(g, conics);
    const float sigma_max = alpha_min_sigma(opacities[g]);
    const bool masked = count <= GSS_MASKED_TILES;
    uint mask = 0u, bit = 1u;
    count = 0;
    for (int ty = lo.y; ty < hi.y; ++ty)
      for (int tx = lo.x; tx < hi.x; ++tx, bit <<= 1)
        if (tile_reaches_alpha_min(mean, conic, sigma_max, tx, ty)) {
          ++count;
          mask |= bit;  // only read back for a masked box
        }
    if (masked) tile_masks[g] = mask;
  }
  tile_counts[g] = count;
}

// bin_emit: one work-item per Gaussian; fills its slots offsets[g] .. offsets[g + 1] in row-major tile
// order (ty outer, tx inner). Depths are positive, so their float bits order like the floats.
__kernel void bin_emit(__global const float2* means2d,  // [N]
                       __global const int2* radii,      // [N]
                       __global const float* depths,    // [N]
                       __global const float* conics,    // [N, 3] (read when cull_tiles)
                       __global const float* opacities, // [N] (read when cull_tiles)
                       __global const uint* tile_masks, // [N] bin_count_tiles
                       const uint n,
                       const int tiles_x,
                       const int tiles_y,
                       const int cull_tiles,
                       __global const uint* offsets,    // [N + 1] exclusive scan of the tile counts
                       __global ulong* keys,            // [M] tile id << 32 | depth bits
                       __global uint* slots,            // [M] j (the emission slot, sorted along)
                       __global uint* slot_gauss) {     // [M] Gaussian of slot j
  const uint g = get_global_id(0);
  if (g >= n) return;
  int2 lo, hi;
  const float2 mean = means2d[g];
  tile_rect(mean, radii[g], tiles_x, tiles_y, &lo, &hi);
  const ulong depth_bits = (ulong)as_uint(depths[g]);
  uint j = offsets[g];
  const int w = hi.x - lo.x, area = max(w, 0) * max(hi.y - lo.y, 0);
  if (cull_tiles && area <= GSS_MASKED_TILES) {
    for (uint mask = area > 0 ? tile_masks[g] : 0u; mask != 0u; mask &= mask - 1u) {
      const int b = 31 - (int)clz(mask & (0u - mask));  // the lowest kept tile
      const int tx = lo.x + b % w, ty = lo.y + b / w;
      keys[j] = ((ulong)(uint)(ty * tiles_x + tx) << 32) | depth_bits;
      slots[j] = j;
      slot_gauss[j] = g;
      ++j;
    }
    return;
  }
  const float3 conic = cull_tiles ? vload3(g, conics) : (float3)(0.f);
  const float sigma_max = cull_tiles ? alpha_min_sigma(opacities[g]) : 0.f;
  for (int ty = lo.y; ty < hi.y; ++ty) {
    for (int tx = lo.x; tx < hi.x; ++tx) {
      if (cull_tiles && !tile_reaches_alpha_min(mean, conic, sigma_max, tx, ty)) continue;
      keys[j] = ((ulong)(uint)(ty * tiles_x + tx) << 32) | depth_bits;
      slots[j] = j;
      slot_gauss[j] = g;
      ++j;
    }
  }
}

// bin_tile_ranges: one work-item per sorted intersection; the first and last of each tile's run write
// its start and end. tile_ranges is zeroed beforehand, so empty tiles read [0, 0).
__kernel void bin_tile_ranges(__global const ulong* sorted_keys,  // [M] ascending
                              const uint m,
                              __global uint2* tile_ranges) {      // [tiles_y * tiles_x]
  const uint j = get_global_id(0);
  if (j >= m) return;
  const uint tile = (uint)(sorted_keys[j] >> 32);
  if (j == 0 || (uint)(sorted_keys[j - 1] >> 32) != tile) tile_ranges[tile].x = j;
  if (j + 1 == m || (uint)(sorted_keys[j + 1] >> 32) != tile) tile_ranges[tile].y = j + 1;
}
