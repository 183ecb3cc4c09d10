// One rasterizer test problem, shared by the reference's finite-difference test and the device stage test:
// random splats plus a dense high-opacity cluster (early stop) and a front splat whose alpha hits 0.999, on
// a 40x36 image (3 x 3 tiles, the last row and column partial), binned by bin_ref, with random cotangents.
#pragma once
#include <cstdint>
#include <vector>

#include "reference/bin_ref.h"
#include "reference/raster_ref.h"

namespace gss::ref {

struct RasterProblem {
  int w = 40, h = 36;
  Splats2D splats;
  std::vector<int> radii;      // [N, 2] the splats' binning radii
  std::vector<double> depths;  // [N]
  TileBins bins;
  std::vector<double> v_render, v_alpha;  // [H, W, 3], [H, W]
};

RasterProblem make_raster_problem(uint64_t seed);

// Adds a splat with 2D standard deviations (sx, sy) and correlation rho; its radius and depth go to
// radii / depths for binning.
void add_splat(Splats2D& s, std::vector<int>& radii, std::vector<double>& depths, double mx, double my, double sx,
               double sy, double rho, double opacity, const double rgb[3], double depth);

}  // namespace gss::ref
