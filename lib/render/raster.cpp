#include "render/raster.h"

#include <string>

#include "core/error.h"

namespace gss {
namespace {

constexpr int kGradsPerIsect = 10;  // NGRAD in raster_bwd.cl

void check_tile_fits(const Context& ctx) {
  if (ctx.device().max_work_group_size < size_t(kTileSize * kTileSize))
    throw Error("device " + ctx.device().label + " allows work-groups of " +
                std::to_string(ctx.device().max_work_group_size) + " items; the rasterizer needs " +
                std::to_string(kTileSize * kTileSize) + " (one per pixel of a 16x16 tile)");
}

// Gaussians per backward batch: as many as the device's local memory holds (at most 32).
int backward_batch(const Context& ctx) {
  const uint64_t per_gaussian = (uint64_t(kGradsPerIsect) * kTileSize * kTileSize + 16) * sizeof(float);
  const uint64_t budget = ctx.device().local_mem_bytes > 1024 ? ctx.device().local_mem_bytes - 1024 : 0;
  int batch = 32;
  while (batch > 1 && batch * per_gaussian > budget) batch /= 2;
  return batch;
}

cl_float4 background_arg(const std::array<float, 3>& bg) { return cl_float4{{bg[0], bg[1], bg[2], 0.f}}; }

}  // namespace

RasterImage raster_fwd(Context& ctx, const Splats& s, const TileBins& bins, int width, int height,
                       const std::array<float, 3>& background) {
  check_tile_fits(ctx);
  RasterImage img;
  img.width = width;
  img.height = height;
  const size_t pixels = size_t(width) * height;
  img.render = Buffer(ctx, "image", pixels * 3 * sizeof(float));
  img.alphas = Buffer(ctx, "image", pixels * sizeof(float));
  img.T_final = Buffer(ctx, "raster state", pixels * sizeof(float));
  img.last_pos = Buffer(ctx, "raster state", pixels * sizeof(int));
  if (pixels == 0) return img;
  cl_kernel k = ctx.kernel("raster_fwd.cl", "raster_fwd");
  set_kernel_args(k, bins.tile_ranges.mem(), bins.sorted_slots.mem(), bins.slot_gauss.mem(), s.means2d->mem(),
                  s.conics->mem(), s.colors->mem(), s.opacities->mem(), background_arg(background), cl_int(width),
                  cl_int(height), cl_int(bins.tiles_x), img.render.mem(), img.alphas.mem(), img.T_final.mem(),
                  img.last_pos.mem());
  const size_t global[2] = {size_t(bins.tiles_x) * kTileSize, size_t(bins.tiles_y) * kTileSize};
  const size_t local[2] = {kTileSize, kTileSize};
  enqueue_kernel(ctx.compute_queue(), k, "raster_fwd", 2, global, local);
  return img;
}

RasterGrads raster_bwd(Context& ctx, const Splats& s, const TileBins& bins, const RasterImage& img,
                       const std::array<float, 3>& background, const Buffer& v_render, const Buffer* v_alphas) {
  check_tile_fits(ctx);
  RasterGrads r;
  const uint32_t n = s.n;
  r.v_means2d = Buffer(ctx, "gradients", n * 2 * sizeof(float));
  r.v_conics = Buffer(ctx, "gradients", n * 3 * sizeof(float));
  r.v_colors = Buffer(ctx, "gradients", n * 3 * sizeof(float));
  r.v_opacities = Buffer(ctx, "gradients", n * sizeof(float));
  r.v_means2d_abs = Buffer(ctx, "gradients", n * sizeof(float));
  if (n == 0) return r;
  Buffer partials(ctx, "raster partials", size_t(bins.n_isects) * kGradsPerIsect * sizeof(float));
  if (size_t(img.width) * img.height > 0 && bins.n_isects > 0) {
    const std::string options = "-DBWD_BATCH=" + std::to_string(backward_batch(ctx));
    cl_kernel k = ctx.kernel("raster_bwd.cl", "raster_bwd", options);
    const cl_mem no_buffer = nullptr;
    set_kernel_args(k, bins.tile_ranges.mem(), bins.sorted_slots.mem(), bins.slot_gauss.mem(), s.means2d->mem(),
                    s.conics->mem(), s.colors->mem(), s.opacities->mem(), background_arg(background),
                    cl_int(img.width), cl_int(img.height), cl_int(bins.tiles_x), img.T_final.mem(),
                    img.last_pos.mem(), v_render.mem(), v_alphas ? v_alphas->mem() : no_buffer, partials.mem());
    const size_t global[2] = {size_t(bins.tiles_x) * kTileSize, size_t(bins.tiles_y) * kTileSize};
    const size_t local[2] = {kTileSize, kTileSize};
    enqueue_kernel(ctx.compute_queue(), k, "raster_bwd", 2, global, local);
  }
  cl_kernel reduce = ctx.kernel("raster_bwd.cl", "raster_reduce",
                                "-DBWD_BATCH=" + std::to_string(backward_batch(ctx)));
  set_kernel_args(reduce, bins.offsets.mem(), partials.mem(), cl_uint(n), r.v_means2d.mem(), r.v_conics.mem(),
                  r.v_colors.mem(), r.v_opacities.mem(), r.v_means2d_abs.mem());
  const size_t global = n;
  enqueue_kernel(ctx.compute_queue(), reduce, "raster_reduce", 1, &global, nullptr);
  return r;
}

}  // namespace gss
