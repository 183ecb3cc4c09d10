#include "render/renderer.h"

#include <cmath>
#include <string>

#include "render/sh.h"

namespace gss {
namespace {

void check_finite(const std::vector<float>& v, size_t per_gaussian, const char* field) {
  for (size_t i = 0; i < v.size(); ++i)
    if (!std::isfinite(v[i]))
      throw InputError("Gaussian " + std::to_string(i / per_gaussian) + ": " + field + " is " +
                       (std::isnan(v[i]) ? "NaN" : "infinite") + "; refusing to render non-finite parameters");
}

}  // namespace

SceneBuffers upload_scene_buffers(Context& ctx, const GaussianSet& gs) {
  const size_t n = gs.size();
  const size_t K = sh_coeff_count(gs.sh_degree);
  if (gs.sh_degree < 0 || gs.sh_degree > 3) throw InputError("SH degree " + std::to_string(gs.sh_degree) + " is not in 0..3");
  if (gs.means.size() != 3 * n || gs.log_scales.size() != 3 * n || gs.quats.size() != 4 * n ||
      gs.sh_coeffs.size() != 3 * K * n)
    throw InputError("Gaussian arrays disagree in size (" + std::to_string(n) + " opacities)");
  check_finite(gs.means, 3, "mean");
  check_finite(gs.log_scales, 3, "log-scale");
  check_finite(gs.quats, 4, "quaternion");
  check_finite(gs.opacity_logits, 1, "opacity logit");
  check_finite(gs.sh_coeffs, 3 * K, "SH coefficient");
  SceneBuffers s;
  s.n = static_cast<uint32_t>(n);
  s.sh_degree = gs.sh_degree;
  s.means = make_buffer(ctx, "gaussians", gs.means);
  s.quats = make_buffer(ctx, "gaussians", gs.quats);
  s.log_scales = make_buffer(ctx, "gaussians", gs.log_scales);
  s.opacity_logits = make_buffer(ctx, "gaussians", gs.opacity_logits);
  s.sh_coeffs = make_buffer(ctx, "gaussians", gs.sh_coeffs);
  return s;
}

Frame render_forward(Context& ctx, const SceneBuffers& scene, const Camera& cam, const RenderSettings& settings,
                     StageTimer* timer) {
  Frame f;
  f.camera = cam;
  f.settings = settings;
  const int degree = settings.sh_degree < 0 ? scene.sh_degree : std::min(settings.sh_degree, scene.sh_degree);

  // A window is projected with the whole view's camera, then treated as the image from binning on.
  const PixelRect window = settings.window.empty() ? whole_view(cam) : settings.window;
  check_window(window, cam);
  stage_start(timer);
  f.projection = scene.projected ? project_unpack(ctx, *scene.projected, scene.opacity_logits, scene.n)
                                 : project_fwd(ctx, scene.geometry(), cam, settings.projection);
  if (!settings.window.empty()) clip_to_window(ctx, f.projection, window);
  f.colors = sh_fwd(ctx, scene.means, scene.sh_coeffs, scene.n, scene.K(), degree, cam);
  stage_stop(timer, ctx, "projection");

  // Times "binning" and "sort" itself.
  const BinInputs bin_in{&f.projection.means2d, &f.projection.radii, &f.projection.depths, &f.projection.conics,
                         &f.projection.opacities, scene.n};
  f.bins = bin_gaussians(ctx, bin_in, window.width(), window.height(), settings.tile_culling, timer);

  stage_start(timer);
  const Splats splats{scene.n, &f.projection.means2d, &f.projection.conics, &f.colors, &f.projection.opacities};
  f.image = raster_fwd(ctx, splats, f.bins, window.width(), window.height(), settings.background);
  stage_stop(timer, ctx, "raster_fwd");
  return f;
}

SceneGrads render_backward(Context& ctx, const SceneBuffers& scene, const Frame& f, const Buffer& v_render,
                           const Buffer* v_alphas, const Buffer* v_depths, StageTimer* timer, float* v_sh_host) {
  SceneGrads g;
  const int degree = f.settings.sh_degree < 0 ? scene.sh_degree : std::min(f.settings.sh_degree, scene.sh_degree);
  const Splats splats{scene.n, &f.projection.means2d, &f.projection.conics, &f.colors, &f.projection.opacities};

  stage_start(timer);
  g.raster = raster_bwd(ctx, splats, f.bins, f.image, f.settings.background, v_render, v_alphas);
  stage_stop(timer, ctx, "raster_bwd");

  stage_start(timer);
  g.geometry = project_bwd(ctx, scene.geometry(), f.projection, f.camera, f.settings.projection,
                           g.raster.v_means2d, g.raster.v_conics, v_depths, &g.raster.v_opacities);
  g.v_sh_coeffs = sh_bwd(ctx, scene.means, scene.sh_coeffs, f.projection.radii, scene.n, scene.K(), degree, f.camera,
                         g.raster.v_colors, g.geometry.v_means, v_sh_host);
  stage_stop(timer, ctx, "projection_bwd");
  return g;
}

std::vector<float> download_render(const Frame& f) {
  return f.image.render.download<float>(size_t(f.image.width) * f.image.height * 3);
}

}  // namespace gss
