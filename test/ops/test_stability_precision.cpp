// Kernel precision variants (KernelPrecision, docs/numerics.md): the fp64 rasterizer agrees with the
// float64 reference more tightly than the default fp32 build, fast-math stays within its looser
// tolerance, and each variant is a program of its own in the cache.
#include <catch2/catch.hpp>
#include <algorithm>
#include <cmath>
#include <tuple>

#include "ops/test_stability_support.h"
#include "support/device.h"

using namespace gss;

namespace {

// 1500 faint wide layers over a 16 x 16 image (as in test_hard_cases): T falls to the 1e-4 stop only after
// ~1000 of them, so float32 compositing and the backward's T restoration lose the most here.
GaussianSet deep_stack() {
  GaussianSet g;
  g.sh_degree = 0;
  g.resize(1500);
  for (size_t i = 0; i < g.size(); ++i) {
    g.means[3 * i] = -0.05f + 0.001f * float(i % 7);
    g.means[3 * i + 1] = 0.02f;
    g.means[3 * i + 2] = 1.9f + 0.001f * float(i);
    for (int k = 0; k < 3; ++k) g.log_scales[3 * i + k] = std::log(k == 1 ? 1.6f : 2.f);  // anisotropic: v_quats != 0
    g.quats[4 * i] = 1.f;
    g.opacity_logits[i] = std::log(0.006f / 0.994f);
    for (int c = 0; c < 3; ++c) g.sh_coeffs[3 * i + c] = 0.3f * float((i + c) % 5) - 0.6f;
  }
  return g;
}

struct Errors {
  double render = 0, grad = 0;  // max abs over the image; worst relative L2 over the gradient tensors
};

Errors errors_vs_reference(const KernelPrecision& p, const GaussianSet& g, const Camera& cam) {
  Context ctx;
  ctx.impl().set_precision(p);
  const size_t pixels = size_t(cam.width) * cam.height;
  const std::vector<float> cot = test::random_normal(3 * pixels, 61);
  const test::RenderRun dev = test::run_device(ctx, g, cam, cot), ref = test::run_reference(g, cam, cot);
  Errors e;
  e.render = test::max_abs_diff(dev.render, ref.render);
  for (int t = 0; t < 5; ++t) e.grad = std::max(e.grad, test::rel_error(*dev.grads()[t], *ref.grads()[t]));
  return e;
}

}  // namespace

TEST_CASE("fp64 rasterizer is closer to float64 than fp32, fast-math stays within its tolerance",
          "[kernel][stability]") {
  if (!test::context().device().fp64) {
    WARN("device " << test::context().device().label << " has no cl_khr_fp64: fp64 build not tested");
    return;
  }
  const Camera deep_cam = test::make_camera(16, 16), cam = test::make_camera(97, 61);
  const GaussianSet deep = deep_stack(), scene = test::random_scene(600, 3, 21, cam, -3.5f, -2.f);
  for (const auto& [name, g, c] : {std::tuple{"1500 layers", &deep, &deep_cam}, std::tuple{"600 random", &scene, &cam}}) {
    const Errors fp32 = errors_vs_reference({}, *g, *c);
    const Errors fp64 = errors_vs_reference({false, true}, *g, *c);
    const Errors fast = errors_vs_reference({true, false}, *g, *c);
    INFO(name << ": render max abs fp32 " << fp32.render << ", fp64 " << fp64.render << ", fast-math " << fast.render);
    INFO(name << ": gradient rel L2 fp32 " << fp32.grad << ", fp64 " << fp64.grad << ", fast-math " << fast.grad);
    // Never worse; on the deep stack, where the compositing dominates, much better. On the random scene the
    // float32 projection and SH colours set the error, which fp64 compositing cannot remove.
    CHECK(fp64.render <= fp32.render);
    CHECK(fp64.grad <= fp32.grad * 1.1);
    if (g == &deep) {
      CHECK(fp64.render < 0.1 * fp32.render);
      CHECK(fp64.grad < 0.1 * fp32.grad);
    }
    CHECK(fast.render < 1e-3);  // native exp and relaxed math: docs/numerics.md
    CHECK(fast.grad < 1e-2);
  }
}

TEST_CASE("each kernel precision is a program of its own in the cache", "[kernel][stability]") {
  Context ctx;
  ctx.impl().set_precision({});
  const int before = ctx.impl().programs().source_builds() + ctx.impl().programs().binary_loads();
  cl_kernel plain = ctx.impl().kernel("raster_fwd.cl", "raster_fwd", "-DGSS_PIX=16");
  ctx.impl().set_precision({true, false});
  cl_kernel fast = ctx.impl().kernel("raster_fwd.cl", "raster_fwd", "-DGSS_PIX=16");
  CHECK(plain != fast);
  CHECK(ctx.impl().programs().source_builds() + ctx.impl().programs().binary_loads() == before + 2);
  ctx.impl().set_precision({});
  CHECK(ctx.impl().kernel("raster_fwd.cl", "raster_fwd", "-DGSS_PIX=16") == plain);  // back to the first one
  if (!ctx.device().fp64) {
    KernelPrecision p;
    p.fp64 = true;
    CHECK_THROWS_WITH(ctx.impl().set_precision(p), Catch::Contains("cl_khr_fp64"));
  }
}
