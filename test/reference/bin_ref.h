// Float64 reference of tile binning and sorting (gsplat _isect_tiles / _isect_offset_encode, one image):
// the tile rectangle of a Gaussian is [floor((m - r) / T), ceil((m + r) / T)) clamped to the grid, per axis.
#pragma once
#include <cstdint>
#include <vector>

namespace gss::ref {

struct TileBins {
  int tile_size = 16;
  int tiles_x = 0, tiles_y = 0;
  std::vector<int> tiles_per_gauss;  // [N] 0 if culled
  std::vector<int64_t> isect_ids;    // [M] sorted ascending: (tile_id << 32) | float32 depth bits
  std::vector<int> flatten_ids;      // [M] Gaussian index per sorted intersection (ties by index)
  std::vector<int> tile_offsets;     // [tiles_y * tiles_x + 1] start of each tile's range; last = M
};

TileBins bin_ref(const std::vector<double>& means2d,  // [N, 2]
                 const std::vector<int>& radii,       // [N, 2]
                 const std::vector<double>& depths,   // [N]
                 int width, int height, int tile_size = 16);

}  // namespace gss::ref
