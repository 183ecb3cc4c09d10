// The float64 pipeline composed from the stage references, and its end-to-end VJP.
#include "reference/render_ref.h"

#include <cmath>

#include "reference/bin_ref.h"

namespace gss::ref {
namespace {

double sigmoid(double x) { return 1.0 / (1.0 + std::exp(-x)); }

std::vector<double> view_dirs(const Scene& scene, const Camera& cam) {
  double campos[3];
  camera_center(cam, campos);
  const size_t n = scene.means.size() / 3;
  std::vector<double> dirs(n * 3);
  for (size_t i = 0; i < n; ++i)
    for (int k = 0; k < 3; ++k) dirs[3 * i + k] = scene.means[3 * i + k] - campos[k];
  return dirs;
}

}  // namespace

Render render_fwd(const Scene& scene, const Camera& cam, const double background[3], const ProjectParams& params) {
  Render r;
  r.projection = project_fwd(scene.means, scene.quats, scene.log_scales, cam, params);
  const size_t n = scene.means.size() / 3;
  r.splats.means2d = r.projection.means2d;
  r.splats.conics = r.projection.conics;
  r.splats.colors = sh_fwd(scene.sh_degree, scene.K, scene.sh_coeffs, view_dirs(scene, cam));
  r.splats.opacities.resize(n);
  for (size_t i = 0; i < n; ++i) r.splats.opacities[i] = sigmoid(scene.opacity_logits[i]);
  // bin_ref skips radii == 0, so culled Gaussians never reach the rasterizer.
  r.bins = bin_ref(r.projection.means2d, r.projection.radii, r.projection.depths, cam.width, cam.height);
  r.image = raster_fwd(r.splats, r.bins, cam.width, cam.height, background);
  return r;
}

SceneGrads render_bwd(const Scene& scene, const Camera& cam, const double background[3],
                      const ProjectParams& params, const std::vector<double>& v_render,
                      const std::vector<double>& v_alpha) {
  const Render r = render_fwd(scene, cam, background, params);
  const size_t n = scene.means.size() / 3;
  SceneGrads out;
  out.raster = raster_bwd(r.splats, r.bins, cam.width, cam.height, background, v_render, v_alpha);

  // Visibility mask: culled Gaussians get exactly zero gradient (their raster grads are already zero).
  std::vector<double> v_colors = out.raster.v_colors;
  for (size_t i = 0; i < n; ++i)
    if (r.projection.radii[2 * i] == 0 && r.projection.radii[2 * i + 1] == 0)
      for (int k = 0; k < 3; ++k) v_colors[3 * i + k] = 0;

  const ShGrads sh = sh_bwd(scene.sh_degree, scene.K, scene.sh_coeffs, view_dirs(scene, cam), v_colors);
  const std::vector<double> v_depths(n, 0.0);
  const ProjectGrads pg = project_bwd(scene.means, scene.quats, scene.log_scales, cam, params,
                                      out.raster.v_means2d, out.raster.v_conics, v_depths);

  out.v_means = pg.v_means;
  for (size_t i = 0; i < 3 * n; ++i) out.v_means[i] += sh.v_dirs[i];  // dirs = mean - campos
  out.v_quats = pg.v_quats;
  out.v_log_scales = pg.v_log_scales;
  out.v_sh_coeffs = sh.v_coeffs;
  out.v_opacity_logits.resize(n);
  for (size_t i = 0; i < n; ++i) {
    const double s = r.splats.opacities[i];
    out.v_opacity_logits[i] = out.raster.v_opacities[i] * s * (1 - s);
  }
  return out;
}

}  // namespace gss::ref
