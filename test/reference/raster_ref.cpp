// Float64 reference of gsplat's rasterize_to_pixels (forward) and its exact VJP.
#include "reference/raster_ref.h"

#include <algorithm>
#include <cmath>

namespace gss::ref {
namespace {

constexpr double kAlphaMax = 0.999;
constexpr double kAlphaMin = 1.0 / 255.0;
constexpr double kTransmittanceMin = 1e-4;

// One composited Gaussian of a pixel, in front-to-back order.
struct Hit {
  int gauss;
  double alpha;     // after the 0.999 clamp
  double t_before;  // transmittance in front of it
  double gexp;      // exp(-sigma)
  double dx, dy;    // mean2d - pixel centre
  bool clamped;     // o exp(-sigma) > 0.999: no gradient to opacity / sigma
};

// Front-to-back compositing of pixel (px, py) over its tile's range; returns the final transmittance.
double composite_pixel(const Splats2D& s, const TileBins& bins, int px, int py, std::vector<Hit>& hits) {
  hits.clear();
  const int tile = (py / bins.tile_size) * bins.tiles_x + px / bins.tile_size;
  const double cx = px + 0.5, cy = py + 0.5;  // pixel centre
  double t = 1.0;
  for (int k = bins.tile_offsets[tile]; k < bins.tile_offsets[tile + 1]; ++k) {
    const int g = bins.flatten_ids[k];
    const double dx = s.means2d[2 * g] - cx, dy = s.means2d[2 * g + 1] - cy;
    const double a = s.conics[3 * g], b = s.conics[3 * g + 1], c = s.conics[3 * g + 2];
    const double sigma = 0.5 * (a * dx * dx + c * dy * dy) + b * dx * dy;
    if (sigma < 0) continue;
    const double gexp = std::exp(-sigma);
    const double raw = s.opacities[g] * gexp;
    const double alpha = std::min(kAlphaMax, raw);
    if (alpha < kAlphaMin) continue;
    const double t_next = t * (1 - alpha);
    if (t_next <= kTransmittanceMin) break;  // gsplat stops before compositing this one
    hits.push_back({g, alpha, t, gexp, dx, dy, raw > kAlphaMax});
    t = t_next;
  }
  return t;
}

}  // namespace

RasterImage raster_fwd(const Splats2D& splats, const TileBins& bins, int width, int height,
                       const double background[3]) {
  RasterImage img;
  img.render.assign(static_cast<size_t>(width) * height * 3, 0.0);
  img.alpha.assign(static_cast<size_t>(width) * height, 0.0);
  img.n_contrib.assign(static_cast<size_t>(width) * height, 0);
  std::vector<Hit> hits;
  for (int py = 0; py < height; ++py)
    for (int px = 0; px < width; ++px) {
      const size_t pix = static_cast<size_t>(py) * width + px;
      const double t_final = composite_pixel(splats, bins, px, py, hits);
      double rgb[3] = {0, 0, 0};
      for (const Hit& h : hits)
        for (int ch = 0; ch < 3; ++ch) rgb[ch] += splats.colors[3 * h.gauss + ch] * h.alpha * h.t_before;
      for (int ch = 0; ch < 3; ++ch) img.render[3 * pix + ch] = rgb[ch] + t_final * background[ch];
      img.alpha[pix] = 1 - t_final;
      img.n_contrib[pix] = static_cast<int>(hits.size());
    }
  return img;
}

RasterGrads raster_bwd(const Splats2D& splats, const TileBins& bins, int width, int height,
                       const double background[3], const std::vector<double>& v_render,
                       const std::vector<double>& v_alpha) {
  const size_t n = splats.opacities.size();
  RasterGrads gr;
  gr.v_means2d.assign(n * 2, 0.0);
  gr.v_conics.assign(n * 3, 0.0);
  gr.v_colors.assign(n * 3, 0.0);
  gr.v_opacities.assign(n, 0.0);
  std::vector<Hit> hits;
  for (int py = 0; py < height; ++py)
    for (int px = 0; px < width; ++px) {
      const size_t pix = static_cast<size_t>(py) * width + px;
      const double t_final = composite_pixel(splats, bins, px, py, hits);
      const double* vr = &v_render[3 * pix];
      const double va = v_alpha[pix];
      // render = sum_k c_k a_k T_k + T_final bg, T_k = prod_{j<k} (1 - a_j), alpha = 1 - T_final.
      // d/da_k: c_k T_k - (behind_k + T_final bg) / (1 - a_k), with behind_k = sum_{j>k} c_j a_j T_j;
      // d alpha / d a_k = T_final / (1 - a_k).
      double behind[3] = {0, 0, 0};
      for (size_t idx = hits.size(); idx-- > 0;) {
        const Hit& h = hits[idx];
        const int g = h.gauss;
        const double* col = &splats.colors[3 * g];
        const double one_minus = 1 - h.alpha;
        double v_a = va * t_final / one_minus;
        for (int ch = 0; ch < 3; ++ch) {
          v_a += vr[ch] * (col[ch] * h.t_before - (behind[ch] + t_final * background[ch]) / one_minus);
          gr.v_colors[3 * g + ch] += vr[ch] * h.alpha * h.t_before;
        }
        for (int ch = 0; ch < 3; ++ch) behind[ch] += col[ch] * h.alpha * h.t_before;
        if (h.clamped) continue;  // alpha = 0.999 is constant here
        // alpha = o exp(-sigma)
        gr.v_opacities[g] += v_a * h.gexp;
        const double v_sigma = -v_a * splats.opacities[g] * h.gexp;
        const double a = splats.conics[3 * g], b = splats.conics[3 * g + 1], c = splats.conics[3 * g + 2];
        gr.v_conics[3 * g] += 0.5 * h.dx * h.dx * v_sigma;
        gr.v_conics[3 * g + 1] += h.dx * h.dy * v_sigma;
        gr.v_conics[3 * g + 2] += 0.5 * h.dy * h.dy * v_sigma;
        // d = mean2d - pixel, so d sigma / d mean2d = d sigma / d d.
        const double gx = v_sigma * (a * h.dx + b * h.dy);
        const double gy = v_sigma * (c * h.dy + b * h.dx);
        gr.v_means2d[2 * g] += gx;
        gr.v_means2d[2 * g + 1] += gy;
      }
    }
  return gr;
}

}  // namespace gss::ref
