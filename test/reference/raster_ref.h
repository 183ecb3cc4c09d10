// Float64 reference of the tile rasterizer (gsplat rasterize_to_pixels semantics): per pixel, front to
// back over the Gaussians of its tile, sigma = 0.5 (a dx^2 + c dy^2) + b dx dy, alpha = min(0.999, o e^-sigma),
// skip sigma < 0 or alpha < 1/255, stop before T (1 - alpha) <= 1e-4; render = sum c alpha T + T_final bg.
#pragma once
#include <vector>

#include "reference/bin_ref.h"

namespace gss::ref {

struct Splats2D {                  // rasterizer inputs for one image, N Gaussians
  std::vector<double> means2d;     // [N, 2]
  std::vector<double> conics;      // [N, 3]
  std::vector<double> colors;      // [N, 3]
  std::vector<double> opacities;   // [N] activated, in [0, 1]
};

struct RasterImage {
  std::vector<double> render;   // [H, W, 3]
  std::vector<double> alpha;    // [H, W] = 1 - T_final
  std::vector<int> n_contrib;   // [H, W] Gaussians composited per pixel
};

RasterImage raster_fwd(const Splats2D& splats, const TileBins& bins, int width, int height,
                       const double background[3]);

struct RasterGrads {
  std::vector<double> v_means2d;      // [N, 2]
  std::vector<double> v_conics;       // [N, 3]
  std::vector<double> v_colors;       // [N, 3]
  std::vector<double> v_opacities;    // [N]
};

// VJP of raster_fwd with cotangents v_render [H, W, 3] and v_alpha [H, W]. The clamp at 0.999 passes no
// gradient to opacity/sigma where o e^-sigma > 0.999 (torch.clamp_max semantics).
RasterGrads raster_bwd(const Splats2D& splats, const TileBins& bins, int width, int height,
                       const double background[3], const std::vector<double>& v_render,
                       const std::vector<double>& v_alpha);

}  // namespace gss::ref
