// Tile binning (host: lib/render/bin.cpp): count the 16x16 tiles each Gaussian's radius box touches,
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

// bin_count_tiles: one work-item per Gaussian.
__kernel void bin_count_tiles(__global const float2* means2d,  // [N]
                              __global const int2* radii,      // [N]
                              const uint n,
                              const int tiles_x,
                              const int tiles_y,
                              __global uint* tile_counts) {    // [N]
  const uint g = get_global_id(0);
  if (g >= n) return;
  int2 lo, hi;
  tile_rect(means2d[g], radii[g], tiles_x, tiles_y, &lo, &hi);
  tile_counts[g] = (uint)(max(hi.x - lo.x, 0) * max(hi.y - lo.y, 0));
}

// bin_emit: one work-item per Gaussian; fills its slots offsets[g] .. offsets[g + 1] in row-major tile
// order (ty outer, tx inner). Depths are positive, so their float bits order like the floats.
__kernel void bin_emit(__global const float2* means2d,  // [N]
                       __global const int2* radii,      // [N]
                       __global const float* depths,    // [N]
                       const uint n,
                       const int tiles_x,
                       const int tiles_y,
                       __global const uint* offsets,    // [N + 1] exclusive scan of the tile counts
                       __global ulong* keys,            // [M] tile id << 32 | depth bits
                       __global uint* slots,            // [M] j (the emission slot, sorted along)
                       __global uint* slot_gauss) {     // [M] Gaussian of slot j
  const uint g = get_global_id(0);
  if (g >= n) return;
  int2 lo, hi;
  tile_rect(means2d[g], radii[g], tiles_x, tiles_y, &lo, &hi);
  const ulong depth_bits = (ulong)as_uint(depths[g]);
  uint j = offsets[g];
  for (int ty = lo.y; ty < hi.y; ++ty) {
    for (int tx = lo.x; tx < hi.x; ++tx, ++j) {
      keys[j] = ((ulong)(uint)(ty * tiles_x + tx) << 32) | depth_bits;
      slots[j] = j;
      slot_gauss[j] = g;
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
