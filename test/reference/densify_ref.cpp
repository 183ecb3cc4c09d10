#include "reference/densify_ref.h"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace gss::ref {
namespace {

// The model with, per row, where it came from: 3 * original index + slot (0: itself or first child,
// 1: second child, 2: clone). Sorting by it gives gsscale's output order.
struct Tagged {
  DensifyModel m;
  std::vector<size_t> origin;
};

std::vector<DensifyTensor*> tensors(DensifyModel& m) {
  return {&m.means, &m.quats, &m.log_scales, &m.opacity, &m.sh};
}

void copy_row(DensifyTensor& dst, const DensifyTensor& src, size_t i, bool zero_moments) {
  for (int c = 0; c < src.width; ++c) {
    const size_t j = i * size_t(src.width) + size_t(c);
    // Read before pushing: dst may be src (clones are appended to the model they come from).
    const double p = src.param[j], m = zero_moments ? 0.0 : src.exp_avg[j], v = zero_moments ? 0.0 : src.exp_avg_sq[j];
    dst.param.push_back(p);
    dst.exp_avg.push_back(m);
    dst.exp_avg_sq.push_back(v);
  }
}

DensifyModel empty_like(const DensifyModel& m) {
  DensifyModel e;
  e.means.width = m.means.width;
  e.quats.width = m.quats.width;
  e.log_scales.width = m.log_scales.width;
  e.opacity.width = m.opacity.width;
  e.sh.width = m.sh.width;
  return e;
}

// Appends row i of src to dst (all tensors and the statistics).
void append(Tagged& dst, Tagged& src, size_t i, bool zero_moments, size_t origin) {
  auto d = tensors(dst.m);
  auto s = tensors(src.m);
  for (size_t t = 0; t < d.size(); ++t) copy_row(*d[t], *s[t], i, zero_moments);
  const double sum = src.m.grad2d_sum[i];
  const uint32_t count = src.m.grad2d_count[i];
  dst.m.grad2d_sum.push_back(sum);
  dst.m.grad2d_count.push_back(count);
  const double screen = src.m.screen_size_max[i];  // split children and clones inherit it, as in gsplat
  dst.m.screen_size_max.push_back(screen);
  dst.origin.push_back(origin);
}

double max_scale(const DensifyModel& m, size_t i) {
  double s = 0.0;
  for (int a = 0; a < 3; ++a) s = std::max(s, std::exp(m.log_scales.param[3 * i + size_t(a)]));
  return s;
}

double sigmoid(double x) {
  return 1.0 / (1.0 + std::exp(-x));
}

// Rotation matrix (row-major) of the normalized quaternion (w, x, y, z).
void rotmat(const double* q_in, double* r) {
  const double len =
      std::max(std::sqrt(q_in[0] * q_in[0] + q_in[1] * q_in[1] + q_in[2] * q_in[2] + q_in[3] * q_in[3]), 1e-12);
  const double w = q_in[0] / len, x = q_in[1] / len, y = q_in[2] / len, z = q_in[3] / len;
  r[0] = 1 - 2 * (y * y + z * z);
  r[1] = 2 * (x * y - w * z);
  r[2] = 2 * (x * z + w * y);
  r[3] = 2 * (x * y + w * z);
  r[4] = 1 - 2 * (x * x + z * z);
  r[5] = 2 * (y * z - w * x);
  r[6] = 2 * (x * z - w * y);
  r[7] = 2 * (y * z + w * x);
  r[8] = 1 - 2 * (x * x + y * y);
}

}  // namespace

void accumulate_grad_stats(DensifyModel& m, const std::vector<double>& v, const std::vector<int>& radii, int width,
                           int height) {
  for (size_t i = 0; i < m.size(); ++i) {
    if (radii[2 * i] <= 0 || radii[2 * i + 1] <= 0) continue;
    const double gx = v[2 * i] * width / 2.0, gy = v[2 * i + 1] * height / 2.0;
    m.grad2d_sum[i] += std::sqrt(gx * gx + gy * gy);
    m.grad2d_count[i] += 1;
    const double screen = double(std::max(radii[2 * i], radii[2 * i + 1])) / std::max(width, height);
    m.screen_size_max[i] = std::max(m.screen_size_max[i], screen);
  }
}

DensifyCounts refine(DensifyModel& model, const DensifyRule& rule, const std::vector<double>& normals) {
  const size_t n = model.size();
  DensifyCounts counts;
  std::vector<bool> dupli(n), split(n);
  for (size_t i = 0; i < n; ++i) {
    const double avg = model.grad2d_sum[i] / std::max<double>(model.grad2d_count[i], 1.0);
    const bool high = avg > rule.grow_grad2d;
    const bool wide = rule.screen_rules && model.screen_size_max[i] > rule.grow_scale2d;
    const bool small = max_scale(model, i) <= rule.grow_scale3d * rule.scene_scale && !wide;
    dupli[i] = high && small;
    split[i] = high && !small;
  }
  if (rule.max_gaussians > 0) {
    // The cap: the candidates in order of decreasing mean gradient (lower index first on ties); those past
    // the budget do not grow.
    std::vector<size_t> cand;
    for (size_t i = 0; i < n; ++i)
      if (dupli[i] || split[i]) cand.push_back(i);
    auto avg = [&](size_t i) { return model.grad2d_sum[i] / std::max<double>(model.grad2d_count[i], 1.0); };
    std::stable_sort(cand.begin(), cand.end(), [&](size_t a, size_t b) { return avg(a) > avg(b); });
    const size_t budget = rule.max_gaussians > n ? rule.max_gaussians - n : 0;
    for (size_t j = budget; j < cand.size(); ++j) dupli[cand[j]] = split[cand[j]] = false;
  }
  for (size_t i = 0; i < n; ++i) {
    counts.cloned += dupli[i];
    counts.split += split[i];
  }

  Tagged cur{model, {}};
  for (size_t i = 0; i < n; ++i) cur.origin.push_back(3 * i);

  // Duplicate: copies appended at the end with zero moments (gsplat's duplicate()).
  for (size_t i = 0; i < n; ++i)
    if (dupli[i]) append(cur, cur, i, true, 3 * i + 2);

  // Split: the rows not split first, then child 0 of every split Gaussian, then child 1 (gsplat's split()).
  Tagged next{empty_like(model), {}};
  for (size_t i = 0; i < cur.origin.size(); ++i)
    if (i >= n || !split[i]) append(next, cur, i, false, cur.origin[i]);
  for (size_t b = 0; b < 2; ++b) {
    for (size_t i = 0; i < n; ++i) {
      if (!split[i]) continue;
      append(next, cur, i, true, 3 * i + b);
      const size_t row = next.origin.size() - 1;
      double r[9], s[3], sn[3];
      rotmat(&cur.m.quats.param[4 * i], r);
      for (int a = 0; a < 3; ++a) {
        s[a] = std::exp(cur.m.log_scales.param[3 * i + size_t(a)]);
        sn[a] = s[a] * normals[6 * i + 3 * b + size_t(a)];
      }
      for (int a = 0; a < 3; ++a) {
        next.m.means.param[3 * row + size_t(a)] =
            cur.m.means.param[3 * i + size_t(a)] + r[3 * a] * sn[0] + r[3 * a + 1] * sn[1] + r[3 * a + 2] * sn[2];
        next.m.log_scales.param[3 * row + size_t(a)] = std::log(s[a] / 1.6);
      }
    }
  }

  // Prune the grown set.
  Tagged kept{empty_like(model), {}};
  for (size_t i = 0; i < next.origin.size(); ++i) {
    bool prune = sigmoid(next.m.opacity.param[i]) < rule.prune_opacity;
    if (rule.prune_big) prune = prune || max_scale(next.m, i) > rule.prune_scale3d * rule.scene_scale;
    if (rule.prune_big && rule.screen_rules) prune = prune || next.m.screen_size_max[i] > rule.prune_scale2d;
    if (prune)
      ++counts.pruned;
    else
      append(kept, next, i, false, next.origin[i]);
  }

  // gsscale's order, then statistics restart from zero.
  std::vector<size_t> order(kept.origin.size());
  std::iota(order.begin(), order.end(), size_t(0));
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return kept.origin[a] < kept.origin[b]; });
  Tagged out{empty_like(model), {}};
  for (size_t i : order) append(out, kept, i, false, kept.origin[i]);
  model = std::move(out.m);
  std::fill(model.grad2d_sum.begin(), model.grad2d_sum.end(), 0.0);
  std::fill(model.grad2d_count.begin(), model.grad2d_count.end(), 0u);
  std::fill(model.screen_size_max.begin(), model.screen_size_max.end(), 0.0);
  return counts;
}

void reset_opacity(DensifyModel& m, double value) {
  for (size_t i = 0; i < m.size(); ++i) {
    const double o = std::min(sigmoid(m.opacity.param[i]), value);
    m.opacity.param[i] = std::log(o / (1.0 - o));
    m.opacity.exp_avg[i] = 0.0;
    m.opacity.exp_avg_sq[i] = 0.0;
  }
}

}  // namespace gss::ref
