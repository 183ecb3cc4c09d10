// Tile binning: each projected Gaussian is assigned to the 16x16 tiles its radius box touches (gsplat's
// _isect_tiles rule), one intersection per (tile, Gaussian), with key (tile id << 32 | float depth bits),
// sorted, then each tile's range of sorted intersections is found.
#pragma once
#include <cstdint>

#include "gsscale/render.h"
#include "render/stage_timer.h"
#include "runtime/buffer.h"
#include "runtime/context.h"

namespace gss {

constexpr int kTileSize = 16;

struct TileBins {
  int tiles_x = 0, tiles_y = 0;
  uint32_t n_isects = 0;  // M
  // Intersections are first emitted Gaussian by Gaussian: slot j in [offsets[g], offsets[g+1]) belongs to g.
  Buffer offsets;        // [N + 1] uint, exclusive scan of the tile counts
  Buffer slot_gauss;     // [M] uint, Gaussian of each emission slot
  Buffer sorted_keys;    // [M] ulong, ascending
  Buffer sorted_slots;   // [M] uint, emission slot of each sorted intersection
  Buffer tile_ranges;    // [tiles_y * tiles_x, 2] uint, [start, end) into the sorted arrays
};

struct BinInputs {
  const Buffer* means2d = nullptr;    // [N, 2] float
  const Buffer* radii = nullptr;      // [N, 2] int, (0, 0) = culled
  const Buffer* depths = nullptr;     // [N] float
  const Buffer* conics = nullptr;     // [N, 3] float (alpha_reach only)
  const Buffer* opacities = nullptr;  // [N] float (alpha_reach only)
  uint32_t n = 0;
};

// Reads back one number (M) to size the buffers. With a timer, the radix sort is charged to "sort" and
// the rest (count, scan, emit, ranges) to "binning".
TileBins bin_gaussians(Context& ctx, const BinInputs& in, int width, int height,
                       TileCulling culling = TileCulling::alpha_reach, StageTimer* timer = nullptr);

}  // namespace gss
