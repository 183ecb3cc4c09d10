// Gradient reduction order: the rasterizer sums per-pixel gradient contributions without atomics, in a
// fixed order (work-item registers, the tile's work-items, then each Gaussian's tiles; cl/raster_bwd.cl).
// Two runs give the same bits, and the float32 sums are as accurate as float32 summation can be: within
// 1e-6 of sum |x| of a float64 sum of the same per-pixel contributions.
#include <catch2/catch.hpp>
#include <algorithm>
#include <cmath>
#include <cstring>

#include "render/renderer.h"
#include "support/device.h"
#include "support/scenes.h"

using namespace gss;

TEST_CASE("gradient reduction: two runs give identical bits and match a float64 sum of the contributions",
          "[kernel][stability]") {
  Context& ctx = test::context();
  // 24 wide Gaussians on a 6 x 4 grid, 80 x 54 pixels each cell, far enough apart that no pixel takes two
  // (alpha < 1/255 at the cell borders): each pixel's contribution alpha * v_render to v_colors can then be
  // recomputed on the host from the projected splats alone (T = 1 in front of every Gaussian). Each covers
  // thousands of pixels over several tiles, so all three reduction levels are exercised.
  const int cols = 6, rows = 4, cell_w = 80, cell_h = 54, width = cols * cell_w, height = rows * cell_h;
  const Camera cam = test::make_camera(width, height);
  GaussianSet g;
  g.sh_degree = 0;
  g.resize(size_t(cols) * rows);
  for (int i = 0; i < cols * rows; ++i) {
    const double z = 4.0, u = (i % cols + 0.5) * cell_w + 0.3 * (i % 3), v = (i / cols + 0.5) * cell_h - 0.2 * (i % 2);
    g.means[3 * i] = float((u - cam.cx) / cam.fx * z - cam.viewmat[3]);
    g.means[3 * i + 1] = float((v - cam.cy) / cam.fy * z - cam.viewmat[7]);
    g.means[3 * i + 2] = float(z - cam.viewmat[11]);
    const float s = float(z * 7.0 / cam.fx);  // sigma 7 px: alpha < 1/255 beyond ~22 px from the centre
    for (int k = 0; k < 3; ++k) g.log_scales[3 * i + k] = std::log(s * (k == 1 ? 0.8f : 1.f));
    g.quats[4 * i] = 1.f;
    g.quats[4 * i + 3] = 0.1f * float(i % 5);
    g.opacity_logits[i] = 2.f;
    for (int c = 0; c < 3; ++c) g.sh_coeffs[3 * i + c] = 0.5f;
  }
  const size_t n = g.size(), pixels = size_t(width) * height;
  const std::vector<float> cot = test::random_normal(3 * pixels, 51);
  const SceneBuffers scene = upload_scene_buffers(ctx, g);
  const Buffer v = make_buffer(ctx, "test", cot);
  auto run = [&] {
    const Frame f = render_forward(ctx, scene, cam, RenderSettings{});
    const SceneGrads grads = render_backward(ctx, scene, f, v);
    return std::make_pair(f.projection.means2d.download<float>(2 * n), grads.raster.v_colors.download<float>(3 * n));
  };
  const auto [means2d, v_colors] = run();
  const auto [means2d_b, v_colors_b] = run();
  CHECK(std::memcmp(v_colors.data(), v_colors_b.data(), v_colors.size() * sizeof(float)) == 0);

  // The same per-pixel contributions, in float as the kernel forms them, summed in double.
  Frame f = render_forward(ctx, scene, cam, RenderSettings{});
  const std::vector<float> conics = f.projection.conics.download<float>(3 * n);
  const std::vector<float> opac = f.projection.opacities.download<float>(n);
  std::vector<double> sum(3 * n, 0.0), sum_abs(3 * n, 0.0);
  std::vector<int> taken(pixels, 0);
  for (size_t i = 0; i < n; ++i) {
    for (int py = 0; py < height; ++py)
      for (int px = 0; px < width; ++px) {
        const float dx = means2d[2 * i] - (float(px) + 0.5f), dy = means2d[2 * i + 1] - (float(py) + 0.5f);
        const float sigma = 0.5f * (conics[3 * i] * dx * dx + conics[3 * i + 2] * dy * dy) + conics[3 * i + 1] * dx * dy;
        if (sigma < 0.f) continue;
        const float alpha = std::min(0.999f, opac[i] * std::exp(-sigma));
        if (alpha < 1.f / 255.f) continue;
        const size_t pix = size_t(py) * width + px;
        ++taken[pix];
        for (int c = 0; c < 3; ++c) {
          const float x = alpha * cot[3 * pix + c];
          sum[3 * i + c] += x;
          sum_abs[3 * i + c] += std::abs(x);
        }
      }
  }
  REQUIRE(*std::max_element(taken.begin(), taken.end()) == 1);  // the premise: one Gaussian per pixel
  double worst = 0;
  for (size_t k = 0; k < 3 * n; ++k) {
    REQUIRE(sum_abs[k] > 0);
    worst = std::max(worst, std::abs(double(v_colors[k]) - sum[k]) / sum_abs[k]);
  }
  INFO("worst |float32 reduction - float64 sum| / sum|x|: " << worst);
  CHECK(worst < 1e-6);
}
