// Float64 reference of gsplat's tile binning (_isect_tiles + _isect_offset_encode) for one image.
#include "reference/bin_ref.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numeric>

namespace gss::ref {

TileBins bin_ref(const std::vector<double>& means2d, const std::vector<int>& radii,
                 const std::vector<double>& depths, int width, int height, int tile_size) {
  TileBins out;
  out.tile_size = tile_size;
  out.tiles_x = (width + tile_size - 1) / tile_size;
  out.tiles_y = (height + tile_size - 1) / tile_size;
  const size_t n = depths.size();
  out.tiles_per_gauss.assign(n, 0);

  struct Isect {
    int64_t key;
    int gauss;
  };
  std::vector<Isect> isects;
  for (size_t i = 0; i < n; ++i) {
    if (radii[2 * i] <= 0 || radii[2 * i + 1] <= 0) continue;  // culled: (radii > 0).all()
    // Same operation order as gsplat: m / T -+ r / T, then floor / ceil, then clamp to the grid.
    const double tmx = means2d[2 * i] / tile_size, tmy = means2d[2 * i + 1] / tile_size;
    const double trx = static_cast<double>(radii[2 * i]) / tile_size;
    const double try_ = static_cast<double>(radii[2 * i + 1]) / tile_size;
    const int x0 = std::clamp(static_cast<int>(std::floor(tmx - trx)), 0, out.tiles_x);
    const int y0 = std::clamp(static_cast<int>(std::floor(tmy - try_)), 0, out.tiles_y);
    const int x1 = std::clamp(static_cast<int>(std::ceil(tmx + trx)), 0, out.tiles_x);
    const int y1 = std::clamp(static_cast<int>(std::ceil(tmy + try_)), 0, out.tiles_y);
    out.tiles_per_gauss[i] = (x1 - x0) * (y1 - y0);

    // The sort key uses the float32 depth's bit pattern (positive depths sort like their floats).
    const float depth_f = static_cast<float>(depths[i]);
    uint32_t depth_bits;
    std::memcpy(&depth_bits, &depth_f, 4);
    for (int ty = y0; ty < y1; ++ty)
      for (int tx = x0; tx < x1; ++tx) {
        const int64_t tile_id = static_cast<int64_t>(ty) * out.tiles_x + tx;
        isects.push_back({(tile_id << 32) | static_cast<int64_t>(depth_bits), static_cast<int>(i)});
      }
  }
  // Stable sort of keys in emission order = ties broken by Gaussian index.
  std::stable_sort(isects.begin(), isects.end(), [](const Isect& a, const Isect& b) { return a.key < b.key; });

  out.isect_ids.resize(isects.size());
  out.flatten_ids.resize(isects.size());
  for (size_t k = 0; k < isects.size(); ++k) {
    out.isect_ids[k] = isects[k].key;
    out.flatten_ids[k] = isects[k].gauss;
  }
  const int n_tiles = out.tiles_x * out.tiles_y;
  out.tile_offsets.assign(n_tiles + 1, 0);
  size_t k = 0;
  for (int t = 0; t <= n_tiles; ++t) {
    while (k < isects.size() && (isects[k].key >> 32) < t) ++k;
    out.tile_offsets[t] = static_cast<int>(k);
  }
  return out;
}

}  // namespace gss::ref
