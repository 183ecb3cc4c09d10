// The rasterizer test problem (reference/raster_problem.h).
#include "reference/raster_problem.h"

#include <cmath>
#include <random>

namespace gss::ref {

void add_splat(Splats2D& s, std::vector<int>& radii, std::vector<double>& depths, double mx, double my, double sx,
               double sy, double rho, double opacity, const double rgb[3], double depth) {
  const double c00 = sx * sx, c11 = sy * sy, c01 = rho * sx * sy;
  const double det = c00 * c11 - c01 * c01;
  s.means2d.insert(s.means2d.end(), {mx, my});
  s.conics.insert(s.conics.end(), {c11 / det, -c01 / det, c00 / det});
  s.colors.insert(s.colors.end(), rgb, rgb + 3);
  s.opacities.push_back(opacity);
  radii.push_back(static_cast<int>(std::ceil(3.33 * sx)));
  radii.push_back(static_cast<int>(std::ceil(3.33 * sy)));
  depths.push_back(depth);
}

RasterProblem make_raster_problem(uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  std::normal_distribution<double> nd;
  RasterProblem p;
  std::vector<int>& radii = p.radii;
  std::vector<double>& depths = p.depths;
  for (int i = 0; i < 30; ++i) {
    const double rgb[3] = {u(rng), u(rng), u(rng)};
    add_splat(p.splats, radii, depths, -3 + u(rng) * (p.w + 6), -3 + u(rng) * (p.h + 6), 1.2 + 3 * u(rng),
              1.2 + 3 * u(rng), -0.6 + 1.2 * u(rng), 0.15 + 0.7 * u(rng), rgb, 2 + 8 * u(rng));
  }
  for (int i = 0; i < 12; ++i) {
    const double rgb[3] = {u(rng), u(rng), u(rng)};
    add_splat(p.splats, radii, depths, 12 + nd(rng), 10 + nd(rng), 2 + u(rng), 2 + u(rng),
              -0.3 + 0.6 * u(rng), 0.9 + 0.08 * u(rng), rgb, 1 + 8 * u(rng));
  }
  const double white[3] = {1, 1, 1};
  add_splat(p.splats, radii, depths, 30.5 + 0.003, 20.5 - 0.002, 1.5, 1.5, 0.0, 0.9995, white, 0.5);
  p.bins = gss::ref::bin_ref(p.splats.means2d, radii, depths, p.w, p.h);
  for (int k = 0; k < p.w * p.h * 3; ++k) p.v_render.push_back(nd(rng));
  for (int k = 0; k < p.w * p.h; ++k) p.v_alpha.push_back(nd(rng));
  return p;
}

}  // namespace gss::ref
