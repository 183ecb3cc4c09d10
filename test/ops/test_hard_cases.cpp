// Hard inputs: every output and gradient stays finite and behaves as documented.
#include <catch2/catch.hpp>
#include <algorithm>
#include <cmath>

#include "reference/render_ref.h"
#include "render/renderer.h"
#include "support/device.h"
#include "support/scenes.h"

using namespace gss;

namespace {

struct Result {
  std::vector<float> render, alphas, grads;
  std::vector<int> radii;
};

// Renders, back-propagates a random cotangent, returns the image and all gradients concatenated.
Result render_and_grad(const GaussianSet& gs, const Camera& cam) {
  Context& ctx = test::context();
  const SceneBuffers scene = upload_scene_buffers(ctx, gs);
  const Frame f = render_forward(ctx, scene, cam, RenderSettings{});
  const size_t n = gs.size(), pixels = size_t(cam.width) * cam.height;
  const Buffer v = make_buffer(ctx, "test", test::random_normal(3 * pixels, 5));
  const SceneGrads g = render_backward(ctx, scene, f, v);
  Result r;
  r.render = download_render(f);
  r.alphas = f.image.alphas.download<float>(pixels);
  r.radii = f.projection.radii.download<int>(2 * n);
  for (const Buffer* b : {&g.geometry.v_means, &g.geometry.v_quats, &g.geometry.v_log_scales,
                          &g.geometry.v_opacity_logits, &g.v_sh_coeffs}) {
    const auto h = b->download<float>(b->bytes() / sizeof(float));
    r.grads.insert(r.grads.end(), h.begin(), h.end());
  }
  return r;
}

GaussianSet one_gaussian(float x, float y, float z, float log_scale, float opacity_logit) {
  GaussianSet g;
  g.sh_degree = 0;
  g.resize(1);
  g.means = {x, y, z};
  g.log_scales = {log_scale, log_scale, log_scale};
  g.quats = {1, 0, 0, 0};
  g.opacity_logits = {opacity_logit};
  g.sh_coeffs = {1.f, 0.5f, -0.5f};
  return g;
}

void require_finite(const Result& r) {
  CHECK(test::all_finite(r.render));
  CHECK(test::all_finite(r.alphas));
  CHECK(test::all_finite(r.grads));
}

}  // namespace

TEST_CASE("Gaussians at and behind the near plane are culled and stay finite", "[kernel][stability]") {
  const Camera cam = test::make_camera(64, 48);
  GaussianSet g = test::random_scene(50, 0, 3, cam);
  // camera-space z = world z + 0.1 for make_camera
  g.means[2] = -0.1f;           // exactly on the camera plane
  g.means[5] = -0.1f + 0.01f;   // exactly at the near plane (culled: depth must exceed near)
  g.means[8] = -5.f;            // behind
  g.means[11] = -0.1f + 0.0101f;  // just in front of the near plane
  const Result r = render_and_grad(g, cam);
  require_finite(r);
  CHECK(r.radii[0] == 0);
  CHECK(r.radii[2] == 0);
  CHECK(r.radii[4] == 0);
}

TEST_CASE("Gaussians far outside the image are culled", "[kernel][stability]") {
  const Camera cam = test::make_camera(64, 48);
  GaussianSet g = one_gaussian(100.f, 0.f, 3.f, -3.f, 0.f);
  const Result r = render_and_grad(g, cam);
  require_finite(r);
  CHECK(r.radii[0] == 0);
  for (float a : r.alphas) CHECK(a == 0.f);
}

TEST_CASE("zero and tiny quaternions stay finite", "[kernel][stability]") {
  const Camera cam = test::make_camera(64, 48);
  GaussianSet g = test::random_scene(40, 1, 8, cam, -3.f, -2.f);
  for (int k = 0; k < 4; ++k) g.quats[k] = 0.f;
  for (int k = 0; k < 4; ++k) g.quats[4 + k] = 1e-30f;
  for (int k = 0; k < 4; ++k) g.quats[8 + k] = 1e-7f * (k + 1);
  require_finite(render_and_grad(g, cam));
}

TEST_CASE("scales of 1e-8 and 1e4 stay finite", "[kernel][stability]") {
  const Camera cam = test::make_camera(64, 48);
  GaussianSet g = test::random_scene(40, 0, 9, cam, -3.f, -2.f);
  for (int k = 0; k < 3; ++k) g.log_scales[k] = std::log(1e-8f);
  for (int k = 0; k < 3; ++k) g.log_scales[3 + k] = std::log(1e4f);
  g.log_scales[6] = std::log(1e-8f);  // degenerate: a needle
  g.log_scales[9] = std::log(1e4f);   // a sheet
  require_finite(render_and_grad(g, cam));
}

TEST_CASE("opacity logits of +-20 clamp alpha at 0.999 and stay finite", "[kernel][stability]") {
  const Camera cam = test::make_camera(32, 32);
  GaussianSet g = one_gaussian(0.f, 0.f, 3.f, 1.f, 20.f);  // wide, so pixels near the centre clamp
  const Result r = render_and_grad(g, cam);
  require_finite(r);
  const float max_alpha = *std::max_element(r.alphas.begin(), r.alphas.end());
  CHECK(max_alpha == Approx(0.999f).epsilon(1e-6));
  GaussianSet h = one_gaussian(0.f, 0.f, 3.f, -1.f, -20.f);
  const Result s = render_and_grad(h, cam);
  require_finite(s);
  for (float a : s.alphas) CHECK(a == 0.f);  // alpha < 1/255 everywhere
}

TEST_CASE("thousands of Gaussians in one tile: T reaches the 1e-4 stop", "[kernel][stability]") {
  const Camera cam = test::make_camera(16, 16);
  GaussianSet g = test::random_scene(5000, 0, 12, cam, -3.f, -2.f);
  for (size_t i = 0; i < g.size(); ++i) g.opacity_logits[i] = 3.f;
  const Result r = render_and_grad(g, cam);
  require_finite(r);
  size_t saturated = 0;
  for (float a : r.alphas) saturated += a > 1.f - 2e-4f;
  CHECK(saturated > 100);  // most pixels stopped at T <= 1e-4
}

TEST_CASE("an empty scene and a one-pixel-wide image render the background", "[kernel][stability]") {
  GaussianSet empty;
  empty.sh_degree = 0;
  const Result r = render_and_grad(empty, test::make_camera(40, 30));
  for (float a : r.alphas) CHECK(a == 0.f);
  CHECK(r.render.size() == 40 * 30 * 3);
  const Camera thin = test::make_camera(1, 50);
  const Result s = render_and_grad(test::random_scene(100, 0, 4, thin, -2.f, -1.f), thin);
  require_finite(s);
}

TEST_CASE("NaN parameters are rejected with a clear error", "[kernel][stability]") {
  GaussianSet g = test::random_scene(10, 0, 1, test::make_camera(32, 32));
  g.log_scales[7] = std::nanf("");
  REQUIRE_THROWS_WITH(upload_scene_buffers(test::context(), g), Catch::Contains("Gaussian 2") && Catch::Contains("NaN"));
}

TEST_CASE("a camera centre exactly at a Gaussian's mean (zero SH view direction) stays finite", "[kernel][stability]") {
  const Camera cam = test::make_camera(48, 32);
  GaussianSet g = test::random_scene(30, 3, 17, cam, -3.f, -2.f);
  // make_camera's centre is -t = (-0.05, 0.02, -0.1)
  g.means[0] = -0.05f;
  g.means[1] = 0.02f;
  g.means[2] = -0.1f;
  require_finite(render_and_grad(g, cam));
}

TEST_CASE("Gaussians at depth 1e9 and straddling the near plane stay finite", "[kernel][stability]") {
  const Camera cam = test::make_camera(48, 32);
  GaussianSet g = test::random_scene(30, 1, 18, cam, -3.f, -2.f);
  g.means[2] = 1e9f;        // far but inside the far plane
  g.log_scales[0] = g.log_scales[1] = g.log_scales[2] = std::log(1e7f);
  g.means[5] = -0.1f + 0.02f;  // depth 0.02, a scale reaching behind the camera
  g.log_scales[3] = g.log_scales[4] = g.log_scales[5] = std::log(0.5f);
  require_finite(render_and_grad(g, cam));
}

TEST_CASE("1500 layers in one pixel: T underflow and the backward's T restoration match float64", "[kernel][stability]") {
  const Camera cam = test::make_camera(16, 16);
  // 1500 faint (o = 0.006, alpha just above 1/255), wide Gaussians stacked in depth over the whole image:
  // T falls to ~1e-4 only after hundreds of layers, so the backward divides T back up through all of them.
  GaussianSet g;
  g.sh_degree = 0;
  g.resize(1500);
  for (size_t i = 0; i < g.size(); ++i) {
    const float z = 2.f + 0.001f * float(i);
    g.means[3 * i] = -0.05f;
    g.means[3 * i + 1] = 0.02f;
    g.means[3 * i + 2] = z - 0.1f;
    for (int k = 0; k < 3; ++k) g.log_scales[3 * i + k] = std::log(2.f);
    g.quats[4 * i] = 1.f;
    g.opacity_logits[i] = std::log(0.006f / 0.994f);
    for (int c = 0; c < 3; ++c) g.sh_coeffs[3 * i + c] = 0.3f * float((i + c) % 5) - 0.6f;
  }
  Context& ctx = test::context();
  const SceneBuffers scene = upload_scene_buffers(ctx, g);
  const Frame f = render_forward(ctx, scene, cam, RenderSettings{});
  const size_t pixels = 256;
  const std::vector<float> cot = test::random_normal(3 * pixels, 6);
  const Buffer v = make_buffer(ctx, "test", cot);
  const SceneGrads grads = render_backward(ctx, scene, f, v);
  const double bg[3] = {0, 0, 0};
  const ref::Scene rs = test::to_ref(g);
  const ref::Render r = ref::render_fwd(rs, test::to_ref(cam), bg);
  const ref::SceneGrads rg = ref::render_bwd(rs, test::to_ref(cam), bg, {}, test::to_double(cot),
                                             std::vector<double>(pixels, 0.0));
  const std::vector<float> render = download_render(f);
  CHECK(test::max_rel_error(test::to_double(render), r.image.render, 1.0) < 1e-4);
  INFO("max layers composited in a pixel: " << *std::max_element(r.image.n_contrib.begin(), r.image.n_contrib.end()));
  CHECK(*std::max_element(r.image.n_contrib.begin(), r.image.n_contrib.end()) > 1000);
  const auto v_opacity = test::to_double(grads.geometry.v_opacity_logits.download<float>(g.size()));
  const auto v_sh = test::to_double(grads.v_sh_coeffs.download<float>(3 * g.size()));
  CHECK(test::all_finite(grads.geometry.v_opacity_logits.download<float>(g.size())));
  CHECK(test::rel_error(v_sh, rg.v_sh_coeffs) < 1e-3);
  CHECK(test::rel_error(v_opacity, rg.v_opacity_logits) < 1e-2);
}
