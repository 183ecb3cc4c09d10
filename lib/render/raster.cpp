#include "render/raster.h"

#include <cstdlib>
#include <string>

#include "core/env.h"
#include "gsscale/errors.h"

namespace gss {
namespace {

constexpr int kGradsPerIsect = 9;  // NGRAD in raster_bwd.cl

// Pixels per work-item (GSS_PIX in raster_fwd.cl / raster_bwd.cl): each work-item owns that many
// consecutive pixels of a tile row as one float vector. A CPU device runs a work-group as a loop over its
// work-items, so few fat work-items with explicit SIMD (a whole 16-pixel tile row as one float16) pay
// less loop, barrier and local-memory traffic; a GPU wants one pixel per work-item. On the AVX-512 CPU
// 16 beat 8 and 4 by more than the SIMD width explains (docs/benchmarks.md), so a CPU gets 16 whatever
// its preferred vector width (narrower SIMD runs a float16 as 2 or 4 registers).
// GSS_RASTER_PIX=1|4|8|16 overrides the choice (A/B runs, tests).
int pixels_per_item(const Context& ctx) {
  if (const std::string e = env_text("GSS_RASTER_PIX"); !e.empty()) {
    const int v = std::atoi(e.c_str());
    if (v != 1 && v != 4 && v != 8 && v != 16) throw Error("GSS_RASTER_PIX must be 1, 4, 8 or 16");
    return v;
  }
  return (ctx.device().type & CL_DEVICE_TYPE_CPU) ? 16 : 1;
}

size_t items_per_tile(int pix) { return size_t(kTileSize / pix) * kTileSize; }

void check_tile_fits(const Context& ctx, int pix) {
  if (ctx.device().max_work_group_size < items_per_tile(pix))
    throw Error("device " + ctx.device().label + " allows work-groups of " +
                std::to_string(ctx.device().max_work_group_size) + " items; the rasterizer needs " +
                std::to_string(items_per_tile(pix)) + " (16x16 tile, " + std::to_string(pix) +
                " pixels per work-item)");
}

// Gaussians per backward batch: as many as the device's local memory holds (at most 64). Each Gaussian
// needs NGRAD partials per work-item plus 56 B of staging.
int backward_batch(const Context& ctx, int pix) {
  const uint64_t per_gaussian = (uint64_t(kGradsPerIsect) * items_per_tile(pix) + 14) * sizeof(float);
  const uint64_t budget = ctx.device().local_mem_bytes > 1024 ? ctx.device().local_mem_bytes - 1024 : 0;
  int batch = 64;
  while (batch > 1 && batch * per_gaussian > budget) batch /= 2;
  return batch;
}

// GSS_RASTER_ROW_REACH=0 turns off the rows' skip of the Gaussians they cannot reach (row_reach in
// cl/common.cl), which changes no bit: for A/B runs and the test that checks it.
std::string raster_options(int pix) {
  return "-DGSS_PIX=" + std::to_string(pix) + (env_flag("GSS_RASTER_ROW_REACH", true) ? "" : " -DGSS_NO_ROW_REACH");
}

cl_float4 background_arg(const std::array<float, 3>& bg) { return cl_float4{{bg[0], bg[1], bg[2], 0.f}}; }

}  // namespace

RasterImage raster_fwd(Context& ctx, const Splats& s, const TileBins& bins, int width, int height,
                       const std::array<float, 3>& background) {
  const int pix = pixels_per_item(ctx);
  check_tile_fits(ctx, pix);
  RasterImage img;
  img.width = width;
  img.height = height;
  const size_t pixels = size_t(width) * height;
  img.render = Buffer(ctx, "image", pixels * 3 * sizeof(float));
  img.alphas = Buffer(ctx, "image", pixels * sizeof(float));
  img.T_final = Buffer(ctx, "raster state", pixels * sizeof(float));
  img.last_pos = Buffer(ctx, "raster state", pixels * sizeof(int));
  if (pixels == 0) return img;
  // The cut is a log of the opacity: once per Gaussian here, instead of at every tile intersection it is
  // staged with, in both passes.
  img.cuts = Buffer(ctx, "raster state", size_t(s.n) * sizeof(float));
  if (s.n > 0) {
    cl_kernel kc = ctx.impl().kernel("raster_fwd.cl", "raster_cuts", raster_options(pix));
    set_kernel_args(kc, s.opacities->mem(), bins.offsets.mem(), cl_uint(s.n), img.cuts.mem());
    const size_t n_global = s.n;
    enqueue_kernel(ctx.compute_queue(), kc, "raster_cuts", 1, &n_global, nullptr);
  }
  cl_kernel k = ctx.impl().kernel("raster_fwd.cl", "raster_fwd", raster_options(pix));
  set_kernel_args(k, bins.tile_ranges.mem(), bins.sorted_slots.mem(), bins.slot_gauss.mem(), s.means2d->mem(),
                  s.conics->mem(), s.colors->mem(), s.opacities->mem(), img.cuts.mem(), background_arg(background),
                  cl_int(width), cl_int(height), cl_int(bins.tiles_x), img.render.mem(), img.alphas.mem(),
                  img.T_final.mem(), img.last_pos.mem());
  const size_t global[2] = {size_t(bins.tiles_x) * (kTileSize / pix), size_t(bins.tiles_y) * kTileSize};
  const size_t local[2] = {size_t(kTileSize / pix), kTileSize};
  enqueue_kernel(ctx.compute_queue(), k, "raster_fwd", 2, global, local);
  return img;
}

RasterGrads raster_bwd(Context& ctx, const Splats& s, const TileBins& bins, const RasterImage& img,
                       const std::array<float, 3>& background, const Buffer& v_render, const Buffer* v_alphas) {
  const int pix = pixels_per_item(ctx);
  check_tile_fits(ctx, pix);
  const std::string options = raster_options(pix) + " -DBWD_BATCH=" + std::to_string(backward_batch(ctx, pix));
  RasterGrads r;
  const uint32_t n = s.n;
  r.v_means2d = Buffer(ctx, "gradients", n * 2 * sizeof(float));
  r.v_conics = Buffer(ctx, "gradients", n * 3 * sizeof(float));
  r.v_colors = Buffer(ctx, "gradients", n * 3 * sizeof(float));
  r.v_opacities = Buffer(ctx, "gradients", n * sizeof(float));
  if (n == 0) return r;
  Buffer partials(ctx, "raster partials", size_t(bins.n_isects) * kGradsPerIsect * sizeof(float));
  if (size_t(img.width) * img.height > 0 && bins.n_isects > 0) {
    cl_kernel k = ctx.impl().kernel("raster_bwd.cl", "raster_bwd", options);
    const cl_mem no_buffer = nullptr;
    set_kernel_args(k, bins.tile_ranges.mem(), bins.sorted_slots.mem(), bins.slot_gauss.mem(), s.means2d->mem(),
                    s.conics->mem(), s.colors->mem(), s.opacities->mem(), img.cuts.mem(), background_arg(background),
                    cl_int(img.width), cl_int(img.height), cl_int(bins.tiles_x), img.T_final.mem(), img.last_pos.mem(),
                    v_render.mem(), v_alphas ? v_alphas->mem() : no_buffer, partials.mem());
    const size_t global[2] = {size_t(bins.tiles_x) * (kTileSize / pix), size_t(bins.tiles_y) * kTileSize};
    const size_t local[2] = {size_t(kTileSize / pix), kTileSize};
    enqueue_kernel(ctx.compute_queue(), k, "raster_bwd", 2, global, local);
  }
  cl_kernel reduce = ctx.impl().kernel("raster_bwd.cl", "raster_reduce", options);
  set_kernel_args(reduce, bins.offsets.mem(), partials.mem(), cl_uint(n), r.v_means2d.mem(), r.v_conics.mem(),
                  r.v_colors.mem(), r.v_opacities.mem());
  const size_t global = n;
  enqueue_kernel(ctx.compute_queue(), reduce, "raster_reduce", 1, &global, nullptr);
  return r;
}

}  // namespace gss
