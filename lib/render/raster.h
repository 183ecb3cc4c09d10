// Host side of the tile rasterizer (cl/raster_fwd.cl, cl/raster_bwd.cl).
#pragma once
#include <array>
#include <cstdint>

#include "render/bin.h"
#include "runtime/buffer.h"
#include "runtime/context.h"

namespace gss {

struct Splats {  // rasterizer inputs, N Gaussians
  uint32_t n = 0;
  const Buffer* means2d = nullptr;    // [N, 2]
  const Buffer* conics = nullptr;     // [N, 3]
  const Buffer* colors = nullptr;     // [N, 3]
  const Buffer* opacities = nullptr;  // [N]
};

struct RasterImage {
  int width = 0, height = 0;
  Buffer render;    // [H, W, 3] float
  Buffer alphas;    // [H, W] float, 1 - T_final
  Buffer T_final;   // [H, W] float
  Buffer last_pos;  // [H, W] int
  Buffer cuts;      // [N] float: each binned Gaussian's sigma cut (raster_cuts), computed once for both passes
};

RasterImage raster_fwd(Context& ctx, const Splats& splats, const TileBins& bins, int width, int height,
                       const std::array<float, 3>& background);

struct RasterGrads {
  Buffer v_means2d;      // [N, 2]
  Buffer v_conics;       // [N, 3]
  Buffer v_colors;       // [N, 3]
  Buffer v_opacities;    // [N]
};

// v_alphas may be null (zero cotangent on the alpha image).
RasterGrads raster_bwd(Context& ctx, const Splats& splats, const TileBins& bins, const RasterImage& image,
                       const std::array<float, 3>& background, const Buffer& v_render, const Buffer* v_alphas);

}  // namespace gss
