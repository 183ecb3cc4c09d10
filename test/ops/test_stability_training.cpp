// Training-side hard cases against the float64 references: the loss on constant images (the SSIM
// denominators reduce to C1 * C2) and on 0/1 saturated images, forward and backward; densification of
// Gaussians with all-zero gradient statistics at extreme opacities and scales, and the opacity reset.
#include <catch2/catch.hpp>
#include <algorithm>
#include <cmath>
#include <random>

#include "reference/densify_ref.h"
#include "reference/loss_ref.h"
#include "support/device.h"
#include "support/scenes.h"
#include "train/densify.h"
#include "train/loss.h"
#include "train/model.h"

using namespace gss;

TEST_CASE("loss on constant and 0/1 saturated images: finite, and equal to float64 forward and backward",
          "[kernel][stability]") {
  Context& ctx = test::context();
  const int w = 40, h = 27;
  const size_t n = size_t(w) * h * 3;
  std::mt19937 rng(71);
  std::vector<float> saturated(n), speck(n, 0.f), noise(n);
  for (float& v : saturated) v = float(rng() & 1u);  // every pixel at 0 or 1
  speck[3 * (13 * w + 17) + 1] = 1.f;                  // one lit pixel on black
  for (float& v : noise) v = 0.5f + 1e-4f * float(int(rng() % 201) - 100);  // variance 3e-9, far below C2
  auto constant = [&](float c) { return std::vector<float>(n, c); };
  const std::vector<std::pair<std::vector<float>, std::vector<float>>> cases = {
      {constant(0.f), constant(0.f)},   {constant(0.f), constant(1.f)}, {constant(0.3f), constant(0.7f)},
      {constant(1.f), constant(1.f)},   {saturated, constant(0.f)},    {saturated, constant(1.f)},
      {constant(0.5f), saturated},      {speck, constant(0.f)},        {noise, constant(0.5f)}};
  for (size_t c = 0; c < cases.size(); ++c) {
    INFO("case " << c);
    const auto& [x, y] = cases[c];
    const Buffer bx = make_buffer(ctx, "test", x), by = make_buffer(ctx, "test", y);
    const LossResult dev = image_loss(ctx, bx, by, w, h, 0.2f, true);
    const ref::Loss r = ref::image_loss(test::to_double(x), test::to_double(y), w, h, 0.2, true);
    const std::vector<float> g = dev.v_render.download<float>(n);
    REQUIRE(std::isfinite(dev.loss));
    REQUIRE(test::all_finite(g));
    // Flat windows make SSIM's variances E[x^2] - mu^2 a float32 cancellation: absolute error ~2^-24 mu^2,
    // divided by C2 = 9e-4 in the SSIM ratio, so up to ~6.6e-5 for values near 1 (measured 2.9e-5 for
    // 0.3 vs 0.7). The reference's scale, not a relative 1e-6, is the honest tolerance.
    CHECK(std::abs(dev.ssim - r.ssim) <= 1e-4);
    CHECK(std::abs(dev.loss - r.loss) <= 2e-5 + 1e-6 * r.loss);
    // Gradient entries are O(1 / n); where the reference's is zero (identical images) compare at that
    // scale (measured <= 1.7e-4 / n).
    double worst = 0;
    for (size_t k = 0; k < n; ++k) worst = std::max(worst, std::abs(double(g[k]) - r.v_render[k]));
    CHECK(worst <= 5e-4 / double(n));
  }
}

TEST_CASE("densify: zero gradient statistics at extreme opacities and scales, then the opacity reset",
          "[kernel][stability]") {
  Context& ctx = test::context();
  GaussianSet g = test::random_scene(64, 0, 81, test::make_camera(32, 32));
  const float logits[4] = {-20.f, float(std::log(0.01 / 0.99)), 0.f, 20.f};
  const float scales[4] = {1e-8f, 0.05f, 1.f, 1e4f};
  for (size_t i = 0; i < g.size(); ++i) {
    g.opacity_logits[i] = logits[i % 4];
    for (int k = 0; k < 3; ++k) g.log_scales[3 * i + k] = std::log(scales[(i / 4) % 4]);
  }
  TrainableScene s = make_trainable_scene(ctx, g);  // statistics and moments start at zero
  ref::DensifyModel m;
  m.sh.width = 3;
  const std::vector<float>* p[5] = {&g.means, &g.quats, &g.log_scales, &g.opacity_logits, &g.sh_coeffs};
  ref::DensifyTensor* t[5] = {&m.means, &m.quats, &m.log_scales, &m.opacity, &m.sh};
  for (int i = 0; i < 5; ++i) {
    t[i]->param.assign(p[i]->begin(), p[i]->end());
    t[i]->exp_avg.assign(p[i]->size(), 0.0);
    t[i]->exp_avg_sq.assign(p[i]->size(), 0.0);
  }
  m.grad2d_sum.assign(g.size(), 0.0);
  m.grad2d_count.assign(g.size(), 0u);
  m.screen_size_max.assign(g.size(), 0.0);

  // Step 3000 refines (prune_big since step > reset_every is false here) and then resets the opacity.
  DensifyConfig cfg;
  const DensifyReport rep = densify_step(ctx, s, 3000, 1.f, cfg, 5);
  ref::DensifyRule rule;
  const ref::DensifyCounts counts = ref::refine(m, rule, std::vector<double>(6 * g.size(), 0.0));
  ref::reset_opacity(m, 2.0 * cfg.prune_opacity);
  CHECK(rep.cloned == 0);  // a zero average gradient never grows
  CHECK(rep.split == 0);
  CHECK(counts.cloned + counts.split == 0);
  CHECK(rep.pruned == counts.pruned);  // sigmoid(-20) and the capped logit's neighbours below 0.005
  CHECK(rep.after == m.size());
  const GaussianSet out = download_gaussians(s);
  CHECK(test::all_finite(out.opacity_logits));
  CHECK(test::all_finite(out.means));
  REQUIRE(out.size() == m.size());
  for (size_t i = 0; i < out.size(); ++i) {
    INFO("row " << i);
    CHECK(out.opacity_logits[i] == Approx(m.opacity.param[i]).margin(1e-6));
    CHECK(out.opacity_logits[i] <= float(std::log(0.01 / 0.99)) + 1e-6f);  // reset caps even logit +20
    CHECK(out.log_scales[3 * i] == float(m.log_scales.param[3 * i]));
  }
}
