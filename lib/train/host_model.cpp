#include "train/host_model.h"

#include <algorithm>
#include <cmath>

namespace gss {
namespace {

HostAdamConfig dense_config(uint32_t width, std::vector<double> column_lr_scale) {
  HostAdamConfig c;
  c.width = width;
  c.mode = DeferredMode::dense;
  c.column_lr_scale = std::move(column_lr_scale);
  return c;
}

std::vector<double> sh_scales(int K, double tail) {
  std::vector<double> s(size_t(3) * K, tail);
  for (int k = 0; k < 3; ++k) s[k] = 1.0;
  return s;
}

}  // namespace

HostModel::Group::Group(Context& ctx, size_t rows, uint32_t width_, std::vector<double> column_lr_scale)
    : width(width_),
      param(ctx, "host model", rows * width_),
      m(ctx, "host adam", rows * width_),
      v(ctx, "host adam", rows * width_),
      adam(dense_config(width_, std::move(column_lr_scale)), rows) {}

HostModel::HostModel(Context& ctx, size_t n, int K_, double sh_tail_scale)
    : rows(n),
      K(K_),
      means(ctx, n, 3),
      quats(ctx, n, 4),
      log_scales(ctx, n, 3),
      opacity(ctx, n, 1),
      sh(ctx, n, uint32_t(3 * K_), sh_scales(K_, sh_tail_scale)),
      grad2d_sum(n, 0.f),
      grad2d_count(n, 0),
      screen_size_max(n, 0.f) {}

std::vector<uint32_t> host_cull(const HostModel& model, const Camera& cam, float near_plane, float far_plane) {
  const size_t n = model.rows;
  std::vector<uint8_t> keep(n, 0);
  const auto& V = cam.viewmat;
  // The Jacobian's rows are bounded by f/z * sqrt(1 + lim^2), lim the widest clamp of x/z (y/z).
  const double lim_x = std::max(cam.cx, cam.width - cam.cx) / cam.fx + 0.3 * 0.5 * cam.width / cam.fx;
  const double lim_y = std::max(cam.cy, cam.height - cam.cy) / cam.fy + 0.3 * 0.5 * cam.height / cam.fy;
  const float* means = model.means.param.data();
  const float* scales = model.log_scales.param.data();
#pragma omp parallel for schedule(static)
  for (long long i = 0; i < (long long)n; ++i) {
    const double x = means[3 * i], y = means[3 * i + 1], zw = means[3 * i + 2];
    const double cx = V[0] * x + V[1] * y + V[2] * zw + V[3];
    const double cy = V[4] * x + V[5] * y + V[6] * zw + V[7];
    const double z = V[8] * x + V[9] * y + V[10] * zw + V[11];
    // A margin of 1e-4 relative keeps float-rounded device decisions inside the superset.
    if (!(z > near_plane * (1 - 1e-4)) || !(z < far_plane * (1 + 1e-4))) continue;
    const double s = std::exp(double(std::max({scales[3 * i], scales[3 * i + 1], scales[3 * i + 2]})));
    const double sx = cam.fx / z * std::sqrt(1 + lim_x * lim_x) * s, sy = cam.fy / z * std::sqrt(1 + lim_y * lim_y) * s;
    const double rx = std::ceil(3.33 * std::sqrt(sx * sx + 0.3)) + 1, ry = std::ceil(3.33 * std::sqrt(sy * sy + 0.3)) + 1;
    const double u = cam.fx * cx / z + cam.cx, v = cam.fy * cy / z + cam.cy;
    keep[i] = u + rx > -1 && u - rx < cam.width + 1 && v + ry > -1 && v - ry < cam.height + 1;
  }
  std::vector<uint32_t> ids;
  for (size_t i = 0; i < n; ++i)
    if (keep[i]) ids.push_back(uint32_t(i));
  return ids;
}

}  // namespace gss
