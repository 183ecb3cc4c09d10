// The image split's cut counts (lib/train/image_split.cpp, reference test/reference/split_ref.cpp).
#include "projection_math.cl"

// Balance-aware image splitting (train/image_split.cpp) in one pass: the region `outer` (its halo window)
// is cut at tile line k = 1..lines-1, pixel lo + k * tile along `axis` (0: x, 1: y). Cut k's first half
// sees the window `outer` ending at min(cut + tile, outer's end), its second half the window starting at
// cut - tile. A Gaussian is in the first window from some k on and in the second up to some k (the windows
// only grow, resp. shrink, with k), so it counts once, at its first k, in first_cut and once, at its last
// k, in last_cut: prefix and suffix sums on the host are the two halves' count_visible for every cut. The
// k from the formula is only a start: it is moved until box_meets_window itself holds at k and not at the
// next k down (first) or up (last), so float rounding cannot change a count.
inline int4 with_extent(int4 window, int axis, int start, int end) {
  if (axis == 0) {
    window.x = start;
    window.z = end;
  } else {
    window.y = start;
    window.w = end;
  }
  return window;
}
inline bool in_first_half(float2 m, int2 r, int4 outer, int axis, int lo, int tile, int k) {
  const int end = min(lo + (k + 1) * tile, axis == 0 ? outer.z : outer.w);
  return box_meets_window(m.x, m.y, r.x, r.y, with_extent(outer, axis, axis == 0 ? outer.x : outer.y, end));
}
inline bool in_second_half(float2 m, int2 r, int4 outer, int axis, int lo, int tile, int k) {
  const int4 window = with_extent(outer, axis, lo + (k - 1) * tile, axis == 0 ? outer.z : outer.w);
  return box_meets_window(m.x, m.y, r.x, r.y, window);
}

__kernel void split_counts(const __global float* means,       // [N, 3]
                           const __global float* quats,       // [N, 4]
                           const __global float* log_scales,  // [N, 3]
                           const uint n, const float16 viewmat, const float4 intrin, const int width,
                           const int height, const float eps2d, const float near_plane, const float far_plane,
                           const int4 outer,  // the region's halo window (x0, y0, x1, y1)
                           const int axis, const int lo, const int tile, const int lines,
                           __global uint* first_cut,  // [lines] in/out: Gaussians entering the first half's window at k
                           __global uint* last_cut)   // [lines] in/out: Gaussians last in the second half's window at k
{
  const uint g = get_global_id(0);
  if (g >= n) return;
  // One lane (the program is built without GSS_LANES): lanef is float, lanei int.
  const GaussianLanes gs = load_gaussians(means, quats, log_scales, g, n);
  const Projected o = project_lanes(gs, viewmat, intrin, width, height, eps2d);
  float mx, my;
  int rx, ry;
  screen_box(&o, intrin, width, height, near_plane, far_plane, &mx, &my, &rx, &ry);
  const int2 r = (int2)(rx, ry);
  const float2 m = (float2)(mx, my);
  const float along = axis == 0 ? m.x : m.y, reach = (float)(axis == 0 ? r.x : r.y);
  const float top = (float)(lines - 1);
  if (in_first_half(m, r, outer, axis, lo, tile, lines - 1)) {  // else no cut's first half sees it
    // The box's near edge lies before lo + (k + 1) tile.
    int k = (int)clamp(floor((along - reach - (float)lo) / (float)tile), 1.f, top);
    while (k > 1 && in_first_half(m, r, outer, axis, lo, tile, k - 1)) --k;
    while (!in_first_half(m, r, outer, axis, lo, tile, k)) ++k;
    atomic_inc(&first_cut[k]);
  }
  if (in_second_half(m, r, outer, axis, lo, tile, 1)) {  // else no cut's second half sees it
    // The box's far edge lies after lo + (k - 1) tile.
    int k = (int)clamp(ceil((along + reach - (float)lo) / (float)tile), 1.f, top);
    while (k < lines - 1 && in_second_half(m, r, outer, axis, lo, tile, k + 1)) ++k;
    while (!in_second_half(m, r, outer, axis, lo, tile, k)) --k;
    atomic_inc(&last_cut[k]);
  }
}
