// Float64 reference of balance-aware image splitting's counts (train/image_split.cpp, split_counts in
// cl/image_split.cl): for every tile line a region can be cut at, how many Gaussians the halo windows of its two
// halves see. Plain loops over cuts and Gaussians, windows written out from the definition; shares no code
// with the library.
#pragma once
#include <cstdint>
#include <vector>

#include "reference/project_ref.h"

namespace gss::ref {

struct Rect {  // [x0, x1) x [y0, y1) in pixels
  int x0, y0, x1, y1;
};

struct SplitCounts {
  bool columns = true;          // cut across x (the region is at least as wide as tall), else across y
  std::vector<int64_t> first;   // [lines] first[k]: Gaussians in the first half's halo window at cut k (k >= 1)
  std::vector<int64_t> second;  // [lines] the same for the second half
};

// Cuts k = 1..lines-1 at region start + k * tile along the longer side; each half's window is the half grown
// by one tile on every side, clipped to the view. A Gaussian is in a window when its radii are non-zero and
// its radius box (mean +- radius) meets the window, strict inequalities. `p` is the projection in `width` x
// `height`.
SplitCounts split_counts(const Projection& p, int width, int height, const Rect& region, int tile);

}  // namespace gss::ref
