#include "train/model.h"

namespace gss {

TrainableScene make_trainable_scene(Context& ctx, const GaussianSet& gaussians, bool with_appearance) {
  TrainableScene s;
  if (with_appearance) {
    s.params = upload_scene_buffers(ctx, gaussians);
  } else {
    // Checked and uploaded with a degree-0 stand-in for the SH (3 floats a row, not 3K), then dropped.
    GaussianSet geometry;
    geometry.sh_degree = 0;
    geometry.means = gaussians.means;
    geometry.quats = gaussians.quats;
    geometry.log_scales = gaussians.log_scales;
    geometry.opacity_logits = gaussians.opacity_logits;
    geometry.sh_coeffs.assign(3 * gaussians.size(), 0.f);
    s.params = upload_scene_buffers(ctx, geometry);
    s.params.sh_degree = gaussians.sh_degree;
    s.params.opacity_logits = Buffer();
    s.params.sh_coeffs = Buffer();
  }
  const size_t n = s.params.n, K = s.params.K();
  s.means_adam = make_adam_state(ctx, 3 * n, "adam");
  s.quats_adam = make_adam_state(ctx, 4 * n, "adam");
  s.log_scales_adam = make_adam_state(ctx, 3 * n, "adam");
  if (with_appearance) {
    s.opacity_adam = make_adam_state(ctx, n, "adam");
    s.sh_adam = make_adam_state(ctx, 3 * K * n, "adam");
  }
  s.grad2d_sum = Buffer(ctx, "densify stats", n * sizeof(float));
  s.grad2d_count = Buffer(ctx, "densify stats", n * sizeof(uint32_t));
  s.screen_size_max = Buffer(ctx, "densify stats", n * sizeof(float));
  s.grad2d_sum.fill_zero();
  s.grad2d_count.fill_zero();
  s.screen_size_max.fill_zero();
  return s;
}

GaussianSet download_gaussians(const TrainableScene& s) {
  GaussianSet g;
  g.sh_degree = s.params.sh_degree;
  const size_t n = s.params.n;
  g.means = s.params.means.download<float>(3 * n);
  g.quats = s.params.quats.download<float>(4 * n);
  g.log_scales = s.params.log_scales.download<float>(3 * n);
  g.opacity_logits = s.params.opacity_logits.download<float>(n);
  g.sh_coeffs = s.params.sh_coeffs.download<float>(size_t(3) * s.params.K() * n);
  return g;
}

}  // namespace gss
