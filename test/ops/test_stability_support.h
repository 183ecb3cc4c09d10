// Shared by the test_stability_* files: one render + backward on the device and in the float64 reference,
// with every output and gradient in one comparable shape.
#pragma once
#include <array>
#include <vector>

#include "gsscale/camera.h"
#include "gsscale/gaussians.h"
#include "reference/render_ref.h"
#include "render/renderer.h"
#include "runtime/context.h"
#include "support/scenes.h"

namespace gss::test {

struct RenderRun {  // device results as double, or the reference's
  std::vector<double> render, alphas;
  std::vector<double> v_means, v_quats, v_log_scales, v_opacity_logits, v_sh;
  std::vector<int> radii;  // device only
  // The gradients by tensor, with names for messages.
  std::array<const std::vector<double>*, 5> grads() const {
    return {&v_means, &v_quats, &v_log_scales, &v_opacity_logits, &v_sh};
  }
};
inline const char* const kGradNames[5] = {"v_means", "v_quats", "v_log_scales", "v_opacity_logits", "v_sh"};

// Background black; cotangents v_render [H, W, 3] and v_alpha [H, W] (empty: zero).
inline RenderRun run_device(Context& ctx, const GaussianSet& gs, const Camera& cam, const std::vector<float>& v_render,
                            const std::vector<float>& v_alpha = {}) {
  const SceneBuffers scene = upload_scene_buffers(ctx, gs);
  const Frame f = render_forward(ctx, scene, cam, RenderSettings{});
  const size_t n = gs.size(), pixels = size_t(cam.width) * cam.height;
  const Buffer bvr = make_buffer(ctx, "test", v_render);
  const Buffer bva = make_buffer(ctx, "test", v_alpha.empty() ? std::vector<float>(pixels, 0.f) : v_alpha);
  const SceneGrads g = render_backward(ctx, scene, f, bvr, &bva);
  RenderRun r;
  r.render = to_double(download_render(f));
  r.alphas = to_double(f.image.alphas.download<float>(pixels));
  r.radii = f.projection.radii.download<int>(2 * n);
  r.v_means = to_double(g.geometry.v_means.download<float>(3 * n));
  r.v_quats = to_double(g.geometry.v_quats.download<float>(4 * n));
  r.v_log_scales = to_double(g.geometry.v_log_scales.download<float>(3 * n));
  r.v_opacity_logits = to_double(g.geometry.v_opacity_logits.download<float>(n));
  r.v_sh = to_double(g.v_sh_coeffs.download<float>(3 * n * scene.K()));
  return r;
}

inline RenderRun run_reference(const GaussianSet& gs, const Camera& cam, const std::vector<float>& v_render,
                               const std::vector<float>& v_alpha = {}) {
  const double bg[3] = {0, 0, 0};
  const ref::Scene rs = to_ref(gs);
  const size_t pixels = size_t(cam.width) * cam.height;
  const ref::Render f = ref::render_fwd(rs, to_ref(cam), bg);
  const ref::SceneGrads g = ref::render_bwd(rs, to_ref(cam), bg, {}, to_double(v_render),
                                            v_alpha.empty() ? std::vector<double>(pixels, 0.0) : to_double(v_alpha));
  RenderRun r;
  r.render = f.image.render;
  r.alphas = f.image.alpha;
  r.v_means = g.v_means;
  r.v_quats = g.v_quats;
  r.v_log_scales = g.v_log_scales;
  r.v_opacity_logits = g.v_opacity_logits;
  r.v_sh = g.v_sh_coeffs;
  return r;
}

inline double max_abs_diff(const std::vector<double>& a, const std::vector<double>& b) {
  double m = 0;
  for (size_t i = 0; i < a.size() && i < b.size(); ++i) m = std::max(m, std::abs(a[i] - b[i]));
  return a.size() == b.size() ? m : INFINITY;
}

}  // namespace gss::test
