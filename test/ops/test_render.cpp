// The whole render pipeline (project -> SH -> bin -> sort -> raster, and back) against the float64
// reference, end to end, plus determinism.
#include <catch2/catch.hpp>
#include <cmath>

#include "reference/render_ref.h"
#include "render/renderer.h"
#include "support/device.h"
#include "support/scenes.h"
#include "support/scoped_env.h"

using namespace gss;

namespace {

const std::array<float, 3> kBackground = {0.2f, 0.3f, 0.4f};

struct Run {
  std::vector<float> render, alphas, v_means, v_quats, v_log_scales, v_opacity_logits, v_sh, v_means2d;
};

Run run_device(const GaussianSet& gs, const Camera& cam, const std::vector<float>& v_render,
               const std::vector<float>& v_alpha, TileCulling culling = TileCulling::alpha_reach,
               uint32_t* n_isects = nullptr) {
  Context& ctx = test::context();
  const SceneBuffers scene = upload_scene_buffers(ctx, gs);
  RenderSettings settings;
  settings.background = kBackground;
  settings.tile_culling = culling;
  const Frame f = render_forward(ctx, scene, cam, settings);
  const Buffer bvr = make_buffer(ctx, "test", v_render), bva = make_buffer(ctx, "test", v_alpha);
  const SceneGrads g = render_backward(ctx, scene, f, bvr, &bva);
  if (n_isects) *n_isects = f.bins.n_isects;
  const size_t n = gs.size(), pixels = size_t(cam.width) * cam.height;
  return {download_render(f),
          f.image.alphas.download<float>(pixels),
          g.geometry.v_means.download<float>(3 * n),
          g.geometry.v_quats.download<float>(4 * n),
          g.geometry.v_log_scales.download<float>(3 * n),
          g.geometry.v_opacity_logits.download<float>(n),
          g.v_sh_coeffs.download<float>(3 * n * scene.K()),
          g.raster.v_means2d.download<float>(2 * n)};
}

// Every output and gradient of two runs, bit for bit (one CHECK each, so a failure names the array).
void check_same_bits(const Run& a, const Run& b) {
  CHECK(a.render == b.render);
  CHECK(a.alphas == b.alphas);
  CHECK(a.v_means == b.v_means);
  CHECK(a.v_quats == b.v_quats);
  CHECK(a.v_log_scales == b.v_log_scales);
  CHECK(a.v_opacity_logits == b.v_opacity_logits);
  CHECK(a.v_sh == b.v_sh);
  CHECK(a.v_means2d == b.v_means2d);
}

}  // namespace

TEST_CASE("render forward and backward match the float64 reference end to end", "[kernel]") {
  const Camera cam = test::make_camera(97, 61);  // partial tiles on both axes
  const GaussianSet gs = test::random_scene(600, 3, 21, cam, -3.5f, -2.0f);
  const size_t pixels = size_t(cam.width) * cam.height;
  const std::vector<float> v_render = test::random_normal(3 * pixels, 31), v_alpha = test::random_normal(pixels, 32);
  const Run d = run_device(gs, cam, v_render, v_alpha);

  const double bg[3] = {kBackground[0], kBackground[1], kBackground[2]};
  const ref::Scene rs = test::to_ref(gs);
  const ref::Render r = ref::render_fwd(rs, test::to_ref(cam), bg);
  CHECK(test::max_rel_error(test::to_double(d.render), r.image.render, 1.0) < 1e-4);
  CHECK(test::max_rel_error(test::to_double(d.alphas), r.image.alpha, 1.0) < 1e-4);

  const ref::SceneGrads g =
      ref::render_bwd(rs, test::to_ref(cam), bg, {}, test::to_double(v_render), test::to_double(v_alpha));
  CHECK(test::rel_error(test::to_double(d.v_means2d), g.raster.v_means2d) < 1e-3);
  CHECK(test::rel_error(test::to_double(d.v_means), g.v_means) < 1e-3);
  CHECK(test::rel_error(test::to_double(d.v_quats), g.v_quats) < 1e-3);
  CHECK(test::rel_error(test::to_double(d.v_log_scales), g.v_log_scales) < 1e-3);
  CHECK(test::rel_error(test::to_double(d.v_opacity_logits), g.v_opacity_logits) < 1e-3);
  CHECK(test::rel_error(test::to_double(d.v_sh), g.v_sh_coeffs) < 1e-3);
}

TEST_CASE("two runs of forward + backward give identical bits", "[kernel]") {
  const Camera cam = test::make_camera(128, 80);
  const GaussianSet gs = test::random_scene(3000, 1, 77, cam, -3.5f, -2.0f);
  const size_t pixels = size_t(cam.width) * cam.height;
  const std::vector<float> v_render = test::random_normal(3 * pixels, 1), v_alpha = test::random_normal(pixels, 2);
  const Run a = run_device(gs, cam, v_render, v_alpha), b = run_device(gs, cam, v_render, v_alpha);
  check_same_bits(a, b);
}

TEST_CASE("culling tiles no pixel can reach alpha 1/255 changes no bit, only the pair count", "[kernel]") {
  const Camera cam = test::make_camera(160, 96);
  GaussianSet gs = test::random_scene(1500, 2, 55, cam, -3.0f, -1.2f);  // large splats, many tiles each
  for (size_t i = 0; i < gs.size(); i += 3) gs.opacity_logits[i] = -6.f;  // faint: few tiles reach 1/255
  const size_t pixels = size_t(cam.width) * cam.height;
  const std::vector<float> v_render = test::random_normal(3 * pixels, 8), v_alpha = test::random_normal(pixels, 9);
  uint32_t box = 0, tight = 0;
  const Run a = run_device(gs, cam, v_render, v_alpha, TileCulling::radius_box, &box);
  const Run b = run_device(gs, cam, v_render, v_alpha, TileCulling::alpha_reach, &tight);
  INFO("intersections: radius box " << box << ", alpha reach " << tight);
  CHECK(tight < box * 0.8);
  check_same_bits(a, b);
}

TEST_CASE("rows skipping the Gaussians they cannot reach (row_reach) change no bit", "[kernel]") {
  const Camera cam = test::make_camera(160, 96);
  // Log-scales drawn per axis from a wide range: round and needle-like splats, tilted by random rotations,
  // so the band of rows is often tight; every fourth needle is extreme (one axis 1e-3 of the others), whose
  // conic is nearly singular, and every fifth Gaussian nearly opaque.
  GaussianSet gs = test::random_scene(2500, 1, 91, cam, -5.0f, -1.5f);
  for (size_t i = 0; i < gs.size(); i += 4) gs.log_scales[3 * i + i % 3] -= 7.f;
  for (size_t i = 0; i < gs.size(); i += 5) gs.opacity_logits[i] = 6.f;
  const size_t pixels = size_t(cam.width) * cam.height;
  const std::vector<float> v_render = test::random_normal(3 * pixels, 12), v_alpha = test::random_normal(pixels, 13);
  const Run skipping = run_device(gs, cam, v_render, v_alpha);
  Run every_row;
  {
    const test::ScopedEnv off("GSS_RASTER_ROW_REACH", "0");
    every_row = run_device(gs, cam, v_render, v_alpha);
  }
  check_same_bits(skipping, every_row);
}
