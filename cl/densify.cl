// Densification and pruning (gsplat 1.5 DefaultStrategy, absgrad off, revised opacity off, with its
// screen-size prune but not its screen-size split), done on the device so the model never travels to the
// host. Host side: lib/train/densify.cpp.
//
//   densify_accumulate      after every backward: image-space gradient statistics of visible Gaussians
//   densify_classify        per Gaussian: clone / split / keep, which output rows survive pruning
//   (exclusive_scan of the per-Gaussian output row counts gives each Gaussian's first output row)
//   densify_scatter         generic row copy old -> new for one buffer of w floats per Gaussian
//   densify_split_children  overwrites the mean and log-scale of the rows that are split children
//   densify_reset_opacity   clamps the opacity and zeroes its Adam moments
//   densify_normals         debug: the standard normals the split uses, for the tests
//
// Output order (shared by scatter and split_children through the code bits): for each original Gaussian
// in index order, slot 0 (the Gaussian itself, or its first split child), slot 1 (its second split child),
// slot 2 (its clone); pruned slots are left out. Clone and split never apply to the same Gaussian.

// The results must not depend on whether the compiler fuses a*b+c; keep every operation rounded as written.
#pragma OPENCL FP_CONTRACT OFF

#define DENSIFY_SLOT0 1u   // row: the Gaussian itself, or split child 0
#define DENSIFY_SLOT1 2u   // row: split child 1
#define DENSIFY_CLONE 4u   // row: the appended copy
#define DENSIFY_SPLIT 8u   // flag: slots 0 and 1 are split children (new rows, fresh mean and log-scale)
#define DENSIFY_ROWS 7u
#define DENSIFY_NO_KEY 0xffffffffu  // grow_keys of a Gaussian that is no grow candidate

// Split children have the scale s / 1.6 (per axis); the classify kernel prunes on exactly the value the
// children will store, so this one helper serves both.
inline float child_log_scale(float log_scale) { return log(exp(log_scale) / 1.6f); }

inline float max_scale(float3 log_scale) {
  return fmax(fmax(exp(log_scale.x), exp(log_scale.y)), exp(log_scale.z));
}

// 32-bit integer finalizer (lowbias32, Wellons): every input bit affects every output bit, so chained
// calls over the key fields give independent-looking uniforms from a plain counter.
inline uint mix32(uint x) {
  x ^= x >> 16;
  x *= 0x7feb352du;
  x ^= x >> 15;
  x *= 0x846ca68bu;
  x ^= x >> 16;
  return x;
}

// The standard normal for (seed, step, gaussian, child, axis): a counter-based draw, so it depends on
// nothing but these integers (no state, no thread order). Box-Muller on two uniforms from the hash;
// u1 is in (0, 1] so log(u1) is finite.
inline float split_normal(uint seed, uint step, uint g, uint child, uint axis) {
  uint h = mix32(seed ^ 0x9e3779b9u);
  h = mix32(h ^ step);
  h = mix32(h ^ g);
  h = mix32(h ^ (child * 3u + axis));
  const uint h1 = mix32(h ^ 0x85ebca6bu);
  const uint h2 = mix32(h ^ 0xc2b2ae35u);
  const float u1 = (float)((h1 >> 8) + 1u) * (1.0f / 16777216.0f);
  const float u2 = (float)(h2 >> 8) * (1.0f / 16777216.0f);
  return sqrt(-2.0f * log(u1)) * cos(6.283185307179586f * u2);
}

// The screen size statistic: the larger pixel radius over the larger image side (gsplat's state["radii"]).
inline float screen_size(const __global int* radii, uint row, float max_side) {
  return (float)max(radii[2 * row], radii[2 * row + 1]) / max_side;
}

// Thread mapping: one work-item per Gaussian. Visible (both radii > 0) Gaussians add the length of their
// 2D mean gradient scaled to NDC units (x by W/2, y by H/2, as gsplat), count one more step and keep the
// largest screen size seen. Each Gaussian's statistics are touched by its own work-item only, so the sums
// are deterministic.
__kernel void densify_accumulate(const __global float* v_means2d,  // [N, 2] dL/d(pixel mean)
                                 const __global int* radii,        // [N, 2], (0, 0) = culled
                                 const uint n,
                                 const float half_width, const float half_height, const float max_side,
                                 __global float* grad2d_sum,       // [N] in/out
                                 __global uint* grad2d_count,      // [N] in/out
                                 __global float* screen_size_max)       // [N] in/out
{
  const uint g = get_global_id(0);
  if (g >= n) return;
  if (radii[2 * g] <= 0 || radii[2 * g + 1] <= 0) return;
  const float gx = v_means2d[2 * g] * half_width;
  const float gy = v_means2d[2 * g + 1] * half_height;
  grad2d_sum[g] += sqrt(gx * gx + gy * gy);
  grad2d_count[g] += 1u;
  screen_size_max[g] = fmax(screen_size_max[g], screen_size(radii, g, max_side));
}

// The same for a visible subset (offload modes): row j of the compact gradients belongs to Gaussian ids[j].
// Thread mapping: one work-item per visible row; ids are distinct, so no two items touch one Gaussian.
__kernel void densify_accumulate_subset(const __global float* v_means2d,  // [M, 2]
                                        const __global int* radii,        // [M, 2]
                                        const __global uint* ids,         // [M]
                                        const uint m,
                                        const float half_width, const float half_height, const float max_side,
                                        __global float* grad2d_sum,       // [N] in/out
                                        __global uint* grad2d_count,      // [N] in/out
                                        __global float* screen_size_max)       // [N] in/out
{
  const uint j = get_global_id(0);
  if (j >= m) return;
  if (radii[2 * j] <= 0 || radii[2 * j + 1] <= 0) return;
  const uint g = ids[j];
  const float gx = v_means2d[2 * j] * half_width;
  const float gy = v_means2d[2 * j + 1] * half_height;
  grad2d_sum[g] += sqrt(gx * gx + gy * gy);
  grad2d_count[g] += 1u;
  screen_size_max[g] = fmax(screen_size_max[g], screen_size(radii, j, max_side));
}

// Thread mapping: one work-item per original Gaussian. Decides grow (clone if small, split if large, when
// the mean gradient exceeds grow_grad2d and the cap's rule, computed on the host from grow_keys, admits
// it; without a cap grow_key_min = 0, grow_tie_last = UINT_MAX admit every candidate) and then prune on the
// grown rows: opacity below prune_opacity or, with prune_big, max scale above prune_scale or (with
// screen_rules too) a screen size above prune_scale2d. Split children inherit their parent's screen size,
// as gsplat's split copies the statistics. With screen_rules a candidate whose screen size exceeds
// grow_scale2d is split rather than cloned (nerfstudio's rule: only candidates; gsplat splits them all).
// A clone copies its parent exactly and both split children
// share scale and opacity, so the rows of one Gaussian share a fate, but the code keeps a bit per row so
// the scatter needs no such knowledge. tally[0] counts clones, tally[1] splits (integer atomics: the totals
// do not depend on the order).
__kernel void densify_classify(const __global float* grad2d_sum,      // [N]
                               const __global uint* grad2d_count,     // [N]
                               const __global float* log_scales,      // [N, 3]
                               const __global float* opacity_logits,  // [N]
                               const uint n,
                               const float grow_grad2d,
                               const float grow_scale,    // grow_scale3d * scene_scale
                               const float prune_opacity,
                               const float prune_scale,   // prune_scale3d * scene_scale
                               const uint prune_big,      // 1 after the first opacity reset
                               const __global float* screen_size_max,  // [N] largest screen size since the last refine
                               const float prune_scale2d,
                               const uint screen_rules,   // 1 while the screen-size rules apply
                               const float grow_scale2d,  // with screen_rules, a candidate this wide splits
                               const uint grow_key_min,   // --max-gaussians: grow only key > grow_key_min,
                               const uint grow_tie_last,  //   or key == grow_key_min and g <= grow_tie_last
                               __global uint* grow_keys,  // [N] or null: candidate keys, DENSIFY_NO_KEY if none
                               __global uint* codes,      // [N] DENSIFY_* bits
                               __global uint* counts,     // [N] output rows of this Gaussian (0..2)
                               volatile __global uint* tally)  // [3] clones, splits (added to), unused
{
  const uint g = get_global_id(0);
  if (g >= n) return;
  const uint count = grad2d_count[g];
  // A Gaussian never seen has sum 0 and count 0: average 0, not grown.
  const float avg = grad2d_sum[g] / (float)max(count, 1u);
  const float3 ls = vload3(g, log_scales);
  const float scale = max_scale(ls);
  const bool candidate = avg > grow_grad2d;  // false for NaN too
  // The cap's order: a candidate's mean gradient is >= 0, so its float bits order like the value.
  const uint key = as_uint(avg);
  if (grow_keys) grow_keys[g] = candidate ? key : DENSIFY_NO_KEY;
  const bool high = candidate && (key > grow_key_min || (key == grow_key_min && g <= grow_tie_last));
  // A candidate wide on screen splits even when small in the world (nerfstudio's split_screen_size).
  const bool small = scale <= grow_scale && !(screen_rules && screen_size_max[g] > grow_scale2d);
  const bool clone = high && small;
  const bool split = high && !small;
  const float opacity = 1.0f / (1.0f + exp(-opacity_logits[g]));
  const bool transparent = opacity < prune_opacity;
  const bool too_wide = prune_big && screen_rules && screen_size_max[g] > prune_scale2d;

  uint code = 0u;
  if (split) {
    const float3 child = (float3)(child_log_scale(ls.x), child_log_scale(ls.y), child_log_scale(ls.z));
    const bool pruned = transparent || too_wide || (prune_big && max_scale(child) > prune_scale);
    code = DENSIFY_SPLIT | (pruned ? 0u : (DENSIFY_SLOT0 | DENSIFY_SLOT1));
    atomic_inc(&tally[1]);
  } else {
    const bool pruned = transparent || too_wide || (prune_big && scale > prune_scale);
    if (!pruned) code = DENSIFY_SLOT0 | (clone ? DENSIFY_CLONE : 0u);
    if (clone) atomic_inc(&tally[0]);
  }
  codes[g] = code;
  counts[g] = popcount(code & DENSIFY_ROWS);
}

// Thread mapping: one work-item per original Gaussian g, which copies its row of w floats to each of its
// surviving output rows, from dst row offsets[g] on, in slot order. A row per work-item (rather than a
// float per work-item) keeps each copy a contiguous loop that a CPU device vectorizes, about 10x faster on
// PoCL for SH rows (w = 48); on a GPU neighbouring work-items still cover neighbouring memory. Rows that are
// new (split children, clones) get zeros instead when zero_new is set (Adam moments of new Gaussians start
// at zero); parameters are copied to every row (split_children then overwrites the children's means and
// log-scales).
__kernel void densify_scatter(const __global float* src,     // [N, w]
                              const __global uint* codes,    // [N]
                              const __global uint* offsets,  // [N + 1] exclusive scan of the row counts
                              const uint n,
                              const uint w,
                              const uint zero_new,
                              __global float* dst)           // [M, w], M = offsets[N]
{
  const uint g = get_global_id(0);
  if (g >= n) return;
  const uint code = codes[g];
  const __global float* s = src + (size_t)g * w;
  size_t row = offsets[g];
  for (uint slot = 0; slot < 3u; ++slot) {
    if (!(code & (1u << slot))) continue;
    const bool is_new = (code & DENSIFY_SPLIT) || slot == 2u;
    __global float* d = dst + row * w;
    if (zero_new && is_new) {
      for (uint c = 0; c < w; ++c) d[c] = 0.0f;
    } else {
      for (uint c = 0; c < w; ++c) d[c] = s[c];
    }
    ++row;
  }
}

// Thread mapping: one work-item per original Gaussian; only split Gaussians with surviving children do
// work. Child k gets mean + R(q / |q|) (s * n_k) and log(s / 1.6), with n_k = split_normal(..., k, axis).
// The rotation uses the normalized quaternion (gsplat's F.normalize, eps 1e-12); the stored quaternion is
// copied unnormalized by the scatter.
__kernel void densify_split_children(const __global float* means,       // [N, 3] before the refine
                                     const __global float* quats,       // [N, 4]
                                     const __global float* log_scales,  // [N, 3]
                                     const __global uint* codes,        // [N]
                                     const __global uint* offsets,      // [N + 1]
                                     const uint n,
                                     const uint seed, const uint step,
                                     __global float* new_means,         // [M, 3]
                                     __global float* new_log_scales)    // [M, 3]
{
  const uint g = get_global_id(0);
  if (g >= n) return;
  const uint code = codes[g];
  if (!(code & DENSIFY_SPLIT) || !(code & (DENSIFY_SLOT0 | DENSIFY_SLOT1))) return;
  float4 q = vload4(g, quats);
  q = q / fmax(sqrt(dot(q, q)), 1e-12f);
  const quat qn = {q.x, q.y, q.z, q.w};  // one lane: the program is built without GSS_LANES
  const mat3 R = quat_to_rotmat(qn);
  const float3 ls = vload3(g, log_scales);
  const float3 s = (float3)(exp(ls.x), exp(ls.y), exp(ls.z));
  const float3 child_ls = (float3)(child_log_scale(ls.x), child_log_scale(ls.y), child_log_scale(ls.z));
  const float3 mean = vload3(g, means);
  size_t row = offsets[g];
  for (uint child = 0; child < 2u; ++child) {
    if (!(code & (1u << child))) continue;
    const float3 sn = (float3)(s.x * split_normal(seed, step, g, child, 0u),
                               s.y * split_normal(seed, step, g, child, 1u),
                               s.z * split_normal(seed, step, g, child, 2u));
    const float3 d = (float3)(R.m[0] * sn.x + R.m[1] * sn.y + R.m[2] * sn.z,
                              R.m[3] * sn.x + R.m[4] * sn.y + R.m[5] * sn.z,
                              R.m[6] * sn.x + R.m[7] * sn.y + R.m[8] * sn.z);
    vstore3(mean + d, row, new_means);
    vstore3(child_ls, row, new_log_scales);
    ++row;
  }
}

// Thread mapping: one work-item per Gaussian. logit(min(sigmoid(l), v)) = min(l, logit(v)) since sigmoid
// is monotonic; clamping in logit space leaves every logit below the cap bit-exact (no round trip through
// sigmoid). The opacity's Adam moments restart from zero (gsplat's reset_opa).
__kernel void densify_reset_opacity(__global float* opacity_logits,  // [N] in place
                                    __global float* exp_avg,         // [N] zeroed
                                    __global float* exp_avg_sq,      // [N] zeroed
                                    const uint n,
                                    const float max_logit)           // logit(2 * prune_opacity)
{
  const uint g = get_global_id(0);
  if (g >= n) return;
  opacity_logits[g] = fmin(opacity_logits[g], max_logit);
  exp_avg[g] = 0.0f;
  exp_avg_sq[g] = 0.0f;
}

// Thread mapping: one work-item per Gaussian; writes the six normals its split would use, so the tests
// can feed the very same samples to the float64 reference.
__kernel void densify_normals(const uint n, const uint seed, const uint step,
                              __global float* normals)  // [N, 2, 3]
{
  const uint g = get_global_id(0);
  if (g >= n) return;
  for (uint child = 0; child < 2u; ++child)
    for (uint axis = 0; axis < 3u; ++axis)
      normals[(size_t)g * 6 + child * 3 + axis] = split_normal(seed, step, g, child, axis);
}

