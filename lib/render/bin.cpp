#include "render/bin.h"

#include <algorithm>
#include <string>

#include "render/scan.h"
#include "render/sort.h"

namespace gss {
namespace {

// Bits to hold every value in [0, count): 0 for count <= 1.
int bits_needed(uint64_t count) {
  int bits = 0;
  while (bits < 64 && (count - 1) >> bits) ++bits;
  return count <= 1 ? 0 : bits;
}

// 1D launch of `n` work-items with the kernel's preferred group multiple, within the device limit.
void launch(Context& ctx, cl_kernel k, const char* name, size_t n) {
  size_t multiple = 1, max_wg = 1;
  GSS_CL_CHECK(clGetKernelWorkGroupInfo(k, ctx.device().id, CL_KERNEL_PREFERRED_WORK_GROUP_SIZE_MULTIPLE,
                                        sizeof(multiple), &multiple, nullptr));
  GSS_CL_CHECK(clGetKernelWorkGroupInfo(k, ctx.device().id, CL_KERNEL_WORK_GROUP_SIZE, sizeof(max_wg), &max_wg,
                                        nullptr));
  // A few warps/SIMD widths per group: large enough to fill a GPU core, a multiple of the vector width.
  const size_t local = std::max<size_t>(1, std::min(max_wg, std::max<size_t>(multiple, 1) * 8));
  const size_t global = round_up(n, local);
  enqueue_kernel(ctx.compute_queue(), k, name, 1, &global, &local);
}

}  // namespace

TileBins bin_gaussians(Context& ctx, const BinInputs& in, int width, int height, TileCulling culling,
                       StageTimer* timer) {
  const uint32_t n = in.n;
  const Buffer &means2d = *in.means2d, &radii = *in.radii, &depths = *in.depths;
  const cl_int cull = culling == TileCulling::alpha_reach ? 1 : 0;
  if (cull && (!in.conics || !in.opacities)) throw Error("bin_gaussians: alpha_reach culling needs conics and opacities");
  const cl_mem conics = cull ? in.conics->mem() : nullptr, opacities = cull ? in.opacities->mem() : nullptr;
  if (width <= 0 || height <= 0) throw InputError("bin_gaussians: image size " + std::to_string(width) + "x" +
                                                  std::to_string(height));
  stage_start(timer);
  TileBins bins;
  bins.tiles_x = (width + kTileSize - 1) / kTileSize;
  bins.tiles_y = (height + kTileSize - 1) / kTileSize;
  const size_t n_tiles = size_t(bins.tiles_x) * size_t(bins.tiles_y);
  const int32_t tx = bins.tiles_x, ty = bins.tiles_y;

  Buffer tile_counts(ctx, "bin", size_t(n) * sizeof(cl_uint));
  Buffer tile_masks(ctx, "bin", std::max<size_t>(cull ? n : 0, 1) * sizeof(cl_uint));  // small boxes' kept tiles
  bins.offsets = Buffer(ctx, "bin", (size_t(n) + 1) * sizeof(cl_uint));
  cl_kernel count = ctx.impl().kernel("bin.cl", "bin_count_tiles");
  set_kernel_args(count, means2d.mem(), radii.mem(), conics, opacities, n, tx, ty, cull, tile_counts.mem(),
                  tile_masks.mem());
  launch(ctx, count, "bin_count_tiles", n);
  exclusive_scan(ctx, tile_counts, bins.offsets, n);
  bins.offsets.read(&bins.n_isects, sizeof(uint32_t), size_t(n) * sizeof(uint32_t));  // the one host wait
  const size_t m = bins.n_isects;

  bins.slot_gauss = Buffer(ctx, "bin", m * sizeof(cl_uint));
  bins.sorted_keys = Buffer(ctx, "bin", m * sizeof(cl_ulong));
  bins.sorted_slots = Buffer(ctx, "bin", m * sizeof(cl_uint));
  bins.tile_ranges = Buffer(ctx, "bin", n_tiles * 2 * sizeof(cl_uint));
  bins.tile_ranges.fill_zero();
  if (m == 0) {
    stage_stop(timer, ctx, "binning");
    return bins;
  }

  cl_kernel emit = ctx.impl().kernel("bin.cl", "bin_emit");
  set_kernel_args(emit, means2d.mem(), radii.mem(), depths.mem(), conics, opacities, tile_masks.mem(), n, tx, ty, cull,
                  bins.offsets.mem(), bins.sorted_keys.mem(), bins.sorted_slots.mem(), bins.slot_gauss.mem());
  launch(ctx, emit, "bin_emit", n);
  stage_stop(timer, ctx, "binning");
  radix_sort(ctx, bins.sorted_keys, bins.sorted_slots, m, 32 + bits_needed(n_tiles));
  stage_stop(timer, ctx, "sort");

  cl_kernel ranges = ctx.impl().kernel("bin.cl", "bin_tile_ranges");
  const uint32_t m32 = uint32_t(m);
  set_kernel_args(ranges, bins.sorted_keys.mem(), m32, bins.tile_ranges.mem());
  launch(ctx, ranges, "bin_tile_ranges", m);
  stage_stop(timer, ctx, "binning");
  return bins;
}

}  // namespace gss
