// Float64 reference of the per-cut window counts of balance-aware image splitting.
#include "reference/split_ref.h"

#include <algorithm>

namespace gss::ref {
namespace {

Rect grown(const Rect& r, int tile, int width, int height) {
  return {std::max(r.x0 - tile, 0), std::max(r.y0 - tile, 0), std::min(r.x1 + tile, width),
          std::min(r.y1 + tile, height)};
}

int64_t count_in(const Projection& p, const Rect& w) {
  int64_t count = 0;
  for (size_t i = 0; i < p.depths.size(); ++i) {
    const double mx = p.means2d[2 * i], my = p.means2d[2 * i + 1];
    const int rx = p.radii[2 * i], ry = p.radii[2 * i + 1];
    if (rx > 0 && mx + rx > w.x0 && mx - rx < w.x1 && my + ry > w.y0 && my - ry < w.y1) ++count;
  }
  return count;
}

}  // namespace

SplitCounts split_counts(const Projection& p, int width, int height, const Rect& region, int tile) {
  SplitCounts s;
  s.columns = region.x1 - region.x0 >= region.y1 - region.y0;
  const int lo = s.columns ? region.x0 : region.y0, hi = s.columns ? region.x1 : region.y1;
  const int lines = (hi - lo + tile - 1) / tile;
  s.first.assign(size_t(std::max(lines, 0)), 0);
  s.second.assign(size_t(std::max(lines, 0)), 0);
  for (int k = 1; k < lines; ++k) {
    Rect a = region, b = region;
    (s.columns ? a.x1 : a.y1) = lo + k * tile;
    (s.columns ? b.x0 : b.y0) = lo + k * tile;
    s.first[size_t(k)] = count_in(p, grown(a, tile, width, height));
    s.second[size_t(k)] = count_in(p, grown(b, tile, width, height));
  }
  return s;
}

}  // namespace gss::ref
