// The spatial index of the indexed cull (host side and the conservativeness argument: lib/render/cull_index.cpp,
// docs/offload.md "Culling from a spatial index"). Cells are runs of `cell_size` consecutive entries of a
// Morton-order permutation of the Gaussians; each cell keeps the box of its means and the largest scale.

#include "cull_cell.cl"
#include "projection_math.cl"

// The indexed cull's test of one side of a view (cull_cells, cull_exact; lib/render/cull_index.cpp view_sides):
// P = (n.x, n.y, n.z, k, offset, K, 0, 0) with n the world-space normal, k the
// coefficient of the cell's largest scale and K the magnitude factor of the rounding margin. The largest
// value over the cell's box of n . (m - C) + offset + k S, plus the margin, must be positive.
// A cell's largest scale S from its log-scale limit: at least GSS_EXP of any log-scale <= limit (the 1.001
// covers exp's rounding); 0 for a cell without scales (limit GSS_CULL_NO_SCALE).
#define GSS_CULL_NO_SCALE (-1e30f)
inline float cull_scale(float limit) { return limit > GSS_CULL_NO_SCALE ? GSS_EXP(limit) * 1.001f : 0.f; }

inline bool side_meets(float8 P, float3 dc, float3 h, float mag, float S) {
  const float3 nrm = P.s012;
  const float v = dot(nrm, dc) + dot(fabs(nrm), h) + P.s3 * S + P.s4;
  const float margin = 1e-5f * (P.s5 * mag + P.s3 * S + fabs(P.s4));
  return v + margin > 0.f;
}

// Means this large could overflow the cell test's float arithmetic: their cell always passes instead.
#define GSS_CULL_HUGE 1e30f

// cull_refit: one work-item per cell, for the cells marked in `dirty` (cleared here). From the Gaussians
// with finite means (project_lanes gives a non-finite depth for the others, which visible_radii rejects): the
// box of their means grown by a tolerance, and the largest log-scale they may reach, limit = their largest
// log-scale + log(1.25); lo.w = S = GSS_EXP(limit) * 1.001, at least GSS_EXP of any log-scale <= limit.
// A Gaussian that later leaves its cell's box or passes its limit marks the cell dirty (cull_check), so
// between refits every cell's bounds hold all of its Gaussians. A cell with a huge or infinite value gets
// always = 1 (it passes every view); an empty cell lo > hi (it passes none).
__kernel void cull_refit(const __global float* means,       // [N, 3]
                         const __global float* log_scales,  // [N, 3]
                         const __global uint* perm,         // [N]
                         const uint n, const uint cell_size, const uint cell_count,
                         const float min_tolerance,         // world units
                         __global uint* dirty,              // [cells] in/out
                         __global float4* bounds,           // [cells, 2]: (box lo, limit), (box hi, always)
                         const uint group_cells,
                         __global uint* group_dirty)        // [groups]: set for the group of each refitted cell
{
  const uint c = get_global_id(0);
  if (c >= cell_count || dirty[c] == 0u) return;
  dirty[c] = 0u;
  group_dirty[c / group_cells] = 1u;
  const uint begin = c * cell_size, end = min(begin + cell_size, n);
  float3 a = (float3)(INFINITY), b = (float3)(-INFINITY);
  float l = GSS_CULL_NO_SCALE, always = 0.f;
  for (uint i = begin; i < end; ++i) {
    const uint g = perm[i];
    const float3 m = vload3(g, means);
    if (!finite_bits(m.x) || !finite_bits(m.y) || !finite_bits(m.z)) continue;
    if (fabs(m.x) > GSS_CULL_HUGE || fabs(m.y) > GSS_CULL_HUGE || fabs(m.z) > GSS_CULL_HUGE) always = 1.f;
    a = fmin(a, m);
    b = fmax(b, m);
    const float3 ls = vload3(g, log_scales);
    if (nan_bits(ls.x) || nan_bits(ls.y) || nan_bits(ls.z)) continue;  // NaN radii: never visible
    l = fmax(l, fmax(ls.x, fmax(ls.y, ls.z)));
  }
  if (l > 69.f) always = 1.f;  // exp(69) ~ 1e30: GSS_CULL_HUGE
  if (!(a.x <= b.x)) {         // no finite mean: stays empty
    bounds[2 * c] = (float4)(a, GSS_CULL_NO_SCALE);
    bounds[2 * c + 1] = (float4)(b, always);
    return;
  }
  const float lim = l > GSS_CULL_NO_SCALE ? l + 0.2231436f : GSS_CULL_NO_SCALE;  // + log(1.25)
  const float3 extent = b - a;
  const float tol = fmax(min_tolerance, 0.5f * cull_scale(lim) + 0.1f * fmax(extent.x, fmax(extent.y, extent.z)));
  bounds[2 * c] = (float4)(a - tol, lim);
  bounds[2 * c + 1] = (float4)(b + tol, always);
}

// cull_check: one work-item per Gaussian, in id order (sequential reads): marks the cell of a Gaussian with
// a finite mean that left the cell's box or whose largest log-scale passed the cell's limit (check_cell).
__kernel void cull_check(const __global float* means,       // [N, 3]
                         const __global float* log_scales,  // [N, 3]
                         const __global uint* cell_of,      // [N]
                         const uint n,
                         const __global float4* bounds,     // [cells, 2]
                         __global uint* dirty)              // [cells]
{
  const uint g = get_global_id(0);
  if (g >= n) return;
  check_cell(means, log_scales, g, cell_of[g], bounds, dirty);
}

// cull_group_refit: one work-item per group of `group_cells` consecutive cells, for the groups marked in
// group_dirty (cleared here): the union of its cells' bounds (boxes, largest limit, any always), so a group
// failing a side of a view holds no cell that meets it.
__kernel void cull_group_refit(const __global float4* bounds,  // [cells, 2]
                               const uint cell_count, const uint group_cells, const uint group_count,
                               __global uint* group_dirty,      // [groups] in/out
                               __global float4* group_bounds)   // [groups, 2], as bounds
{
  const uint q = get_global_id(0);
  if (q >= group_count || group_dirty[q] == 0u) return;
  group_dirty[q] = 0u;
  float3 a = (float3)(INFINITY), b = (float3)(-INFINITY);
  float l = GSS_CULL_NO_SCALE, always = 0.f;
  for (uint c = q * group_cells; c < min((q + 1) * group_cells, cell_count); ++c) {
    const float4 lo = bounds[2 * c], hi = bounds[2 * c + 1];
    always = fmax(always, hi.w);
    if (!(lo.x <= hi.x && lo.y <= hi.y && lo.z <= hi.z)) continue;  // an empty cell
    a = fmin(a, lo.xyz);
    b = fmax(b, hi.xyz);
    l = fmax(l, lo.w);
  }
  group_bounds[2 * q] = (float4)(a, l);
  group_bounds[2 * q + 1] = (float4)(b, always);
}

// Whether bounds (lo, limit), (hi, always) may hold a Gaussian the view sees: each of the 6 sides
// (side_meets above) meets the box grown by its largest scale.
inline bool bounds_meet_view(float4 l, float4 u, float4 centre, float16 sides_a, float16 sides_b,
                             float16 sides_c) {
  if (u.w > 0.5f) return true;
  if (!(l.x <= u.x && l.y <= u.y && l.z <= u.z)) return false;  // no finite mean
  const float3 mid = 0.5f * (l.xyz + u.xyz), h = 0.5f * (u.xyz - l.xyz);
  const float3 dc = mid - centre.xyz;
  const float3 am = fabs(mid) + fabs(centre.xyz) + fabs(dc) + h;
  const float mag = am.x + am.y + am.z;
  const float S = cull_scale(l.w);
  return side_meets(sides_a.lo, dc, h, mag, S) && side_meets(sides_a.hi, dc, h, mag, S) &&
         side_meets(sides_b.lo, dc, h, mag, S) && side_meets(sides_b.hi, dc, h, mag, S) &&
         side_meets(sides_c.lo, dc, h, mag, S) && side_meets(sides_c.hi, dc, h, mag, S);
}

// cull_groups: one work-item per group: group_flags[q] = 1 when a cell of the group may meet the view.
__kernel void cull_groups(const __global float4* group_bounds, const uint group_count,
                          const float4 centre,  // camera centre C in world coordinates
                          const float16 sides_a, const float16 sides_b, const float16 sides_c,  // 6 sides
                          __global uint* group_flags)  // [groups]
{
  const uint q = get_global_id(0);
  if (q >= group_count) return;
  group_flags[q] =
      bounds_meet_view(group_bounds[2 * q], group_bounds[2 * q + 1], centre, sides_a, sides_b, sides_c) ? 1u : 0u;
}

// cull_cells: one work-item per cell: flags[c] = 1 when the cell may hold a Gaussian the view sees. Only the
// cells of groups that meet the view are tested, so a view of a large model reads few cells' bounds.
__kernel void cull_cells(const __global float4* bounds, const uint cell_count,
                         const float4 centre,  // camera centre C in world coordinates
                         const float16 sides_a, const float16 sides_b, const float16 sides_c,  // 6 sides
                         const __global uint* group_flags, const uint group_cells,
                         __global uint* flags)  // [cells]
{
  const uint c = get_global_id(0);
  if (c >= cell_count) return;
  flags[c] = group_flags[c / group_cells] != 0u &&
                     bounds_meet_view(bounds[2 * c], bounds[2 * c + 1], centre, sides_a, sides_b, sides_c)
                 ? 1u
                 : 0u;
}

// cull_word_counts: one work-item per 32-bit word of the visibility bitmap: its set bits.
__kernel void cull_word_counts(const __global uint* bits, const uint words, __global uint* counts) {
  const uint w = get_global_id(0);
  if (w >= words) return;
  counts[w] = popcount(bits[w]);
}

// cull_emit: one work-item per word: its visible Gaussians, ascending, at the word's scanned offset, and
// their slots. The other slots already hold -1 (the host fills a fresh map, or resets the previous view's
// slots of a recycled one with cull_unslot), so an empty word, most of them in a view of a large model,
// writes nothing: the per-view cost of the map follows the visible count, not the model.
__kernel void cull_emit(const __global uint* bits, const __global uint* offsets, const uint words,
                        __global uint* ids,   // [M]
                        __global int* slots)  // [N]
{
  const uint w = get_global_id(0);
  if (w >= words) return;
  uint word = bits[w];
  uint j = offsets[w];
  while (word != 0u) {
    const uint b = 31u - clz(word & (0u - word));  // the lowest set bit
    const uint g = w * 32u + b;
    ids[j] = g;
    slots[g] = (int)j;
    ++j;
    word &= word - 1u;
  }
}

// cull_unslot: one work-item per id of a previous visible set: its slot back to -1, so the map holds -1
// everywhere before cull_emit writes the new set's slots.
__kernel void cull_unslot(const __global uint* ids, const uint count, __global int* slots)
{
  const uint j = get_global_id(0);
  if (j < count) slots[ids[j]] = -1;
}

// The index entry (a slot of the Morton permutation) that work-item i of cull_exact and cull_projection
// takes: slot i % cell_size of candidate cell cells[i / cell_size].
inline uint candidate_slot(const __global uint* cells, uint i, uint cell_size) {
  return cells[i / cell_size] * cell_size + i % cell_size;
}

// The exact test of the indexed cull (lib/render/cull_index.cpp): project_visible's rule, run only on the
// Gaussians of the cells whose conservative bounds meet the view (cl/cull.cl cull_cells). Candidate slot
// i * cell_size + k is slot k of candidate cell cells[i], i.e. Gaussian perm[cells[i] * cell_size + k]; a
// visible one sets its bit in `bits` (bit g % 32 of word g / 32), so the ids come out ascending later
// whatever order the cells are tested in. One work-item per GSS_LANES consecutive candidate slots
// (cl/lanes.cl): the cell test per lane, then the projection on the lanes.
__kernel void cull_exact(const __global float* means,       // [N, 3]
                         const __global float* quats,       // [N, 4]
                         const __global float* log_scales,  // [N, 3]
                         const uint n, const float16 viewmat, const float4 intrin, const int width,
                         const int height, const float eps2d, const float near_plane, const float far_plane,
                         const int4 window,
                         const __global uint* perm,   // [N] the index's Morton order
                         const __global uint* cells,  // [candidates] cells meeting the view
                         const uint candidates, const uint cell_size,
                         const __global float4* bounds,  // [cells, 2] cl/cull.cl cull_refit
                         const float4 centre, const float16 sides_a, const float16 sides_b,
                         const float16 sides_c,       // the view's sides (cull_cells)
                         __global uint* bits,         // [ceil(N / 32)] in/out, zero before
                         __global float* projections) // [candidates * cell_size, 8] store_projections, visible only
{
  const uint i0 = get_global_id(0) * GSS_LANES, slots = candidates * cell_size;
  if (i0 >= slots) return;
  // First the cell test with each Gaussian's mean as the box (S bounds its scale too): cheaper than the
  // projection and, by the same argument, never false for a Gaussian the projection keeps. Not in a cell
  // that passes every view (its S need not bound its scales, its means may be huge).
  uint ids[GSS_LANES];
  int keep[GSS_LANES];
  float rows[10][GSS_LANES];  // mean, quaternion, log-scale of each lane's Gaussian
  int any_kept = 0;
  for (int k = 0; k < GSS_LANES; ++k) {
    const uint i = i0 + k;
    const uint slot = i < slots ? candidate_slot(cells, i, cell_size) : n;
    keep[k] = slot < n;
    ids[k] = keep[k] ? perm[slot] : 0u;
    const uint g = ids[k], cell = keep[k] ? cells[i / cell_size] : 0u;
    const float3 mean = vload3(g, means);
    const float4 q = vload4(g, quats);
    const float3 ls = vload3(g, log_scales);
    rows[0][k] = mean.x, rows[1][k] = mean.y, rows[2][k] = mean.z;
    rows[3][k] = q.x, rows[4][k] = q.y, rows[5][k] = q.z, rows[6][k] = q.w;
    rows[7][k] = ls.x, rows[8][k] = ls.y, rows[9][k] = ls.z;
    if (!keep[k]) continue;
    const float S = cull_scale(bounds[2 * cell].w);
    const float3 dc = mean - centre.xyz, h = (float3)(0.f);
    const float3 am = fabs(mean) + fabs(centre.xyz) + fabs(dc);
    const float mag = am.x + am.y + am.z;
    keep[k] = bounds[2 * cell + 1].w > 0.5f ||
              (side_meets(sides_a.lo, dc, h, mag, S) && side_meets(sides_a.hi, dc, h, mag, S) &&
               side_meets(sides_b.lo, dc, h, mag, S) && side_meets(sides_b.hi, dc, h, mag, S) &&
               side_meets(sides_c.lo, dc, h, mag, S) && side_meets(sides_c.hi, dc, h, mag, S));
    any_kept |= keep[k];
  }
  if (!any_kept) return;
  GaussianLanes gs;
  gs.mx = LANES_FROM(rows[0]), gs.my = LANES_FROM(rows[1]), gs.mz = LANES_FROM(rows[2]);
  gs.q.w = LANES_FROM(rows[3]), gs.q.x = LANES_FROM(rows[4]);
  gs.q.y = LANES_FROM(rows[5]), gs.q.z = LANES_FROM(rows[6]);
  gs.lsx = LANES_FROM(rows[7]), gs.lsy = LANES_FROM(rows[8]), gs.lsz = LANES_FROM(rows[9]);
  const Projected o = project_lanes(gs, viewmat, intrin, width, height, eps2d);
  lanef mx, my;
  lanei rx, ry;
  screen_box(&o, intrin, width, height, near_plane, far_plane, &mx, &my, &rx, &ry);
  float meets[GSS_LANES];
  LANES_TO(as_lanef(box_meets_window(mx, my, rx, ry, window)), meets);
  for (int k = 0; k < GSS_LANES; ++k) {
    keep[k] = keep[k] && as_int(meets[k]) != 0;
    if (keep[k]) atomic_or(&bits[ids[k] >> 5], 1u << (ids[k] & 31u));
  }
  store_projections(&o, intrin, rx, ry, keep, i0, projections);
}

// cull_projection: one work-item per candidate slot, as cull_exact: a visible Gaussian's projection record
// moves to its place in the visible set, j = the word's scanned offset plus the set bits below its own.
__kernel void cull_projection(const __global uint* perm, const __global uint* cells, const uint candidates,
                              const uint cell_size, const uint n,
                              const __global uint* bits,         // [ceil(N / 32)] cull_exact
                              const __global uint* offsets,      // [words + 1] exclusive scan of their counts
                              const __global float* projections, // [candidates * cell_size, 8] cull_exact
                              __global float* visible)           // [M, 8]
{
  const uint i = get_global_id(0);
  if (i >= candidates * cell_size) return;
  const uint slot = candidate_slot(cells, i, cell_size);
  if (slot >= n) return;
  const uint g = perm[slot], word = bits[g >> 5], below = (1u << (g & 31u)) - 1u;
  if (!((word >> (g & 31u)) & 1u)) return;
  vstore8(vload8(i, projections), offsets[g >> 5] + popcount(word & below), visible);
}
