#include "train/spatial_order.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <string>

#include "core/morton.h"
#include "gsscale/errors.h"

namespace gss {

std::vector<uint32_t> morton_order(const std::vector<float>& means) {
  constexpr int kBits = 21;
  const size_t n = means.size() / 3;
  if (means.size() % 3 != 0) throw Error("morton_order: means must be [N, 3]");
  auto finite = [&](size_t i) {
    return std::isfinite(means[i * 3]) && std::isfinite(means[i * 3 + 1]) && std::isfinite(means[i * 3 + 2]);
  };
  double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
  for (size_t i = 0; i < n; ++i) {
    if (!finite(i)) continue;
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::min(lo[a], double(means[i * 3 + a]));
      hi[a] = std::max(hi[a], double(means[i * 3 + a]));
    }
  }
  const double cells = double(1u << kBits);
  std::vector<uint64_t> keys(n);
  for (size_t i = 0; i < n; ++i) {
    if (!finite(i)) {
      keys[i] = ~uint64_t(0);
      continue;
    }
    uint32_t q[3];
    for (int a = 0; a < 3; ++a) {
      const double e = hi[a] - lo[a];
      const double t = e > 0 ? (double(means[i * 3 + a]) - lo[a]) / e * cells : 0.0;
      q[a] = uint32_t(std::clamp(t, 0.0, cells - 1));
    }
    keys[i] = morton_code3(q[0], q[1], q[2], kBits);
  }
  std::vector<uint32_t> order(n);
  std::iota(order.begin(), order.end(), 0u);
  std::stable_sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) { return keys[a] < keys[b]; });
  return order;
}

GaussianSet permuted(const GaussianSet& g, const std::vector<uint32_t>& order) {
  const size_t n = g.size();
  if (order.size() != n) throw Error("permuted: " + std::to_string(order.size()) + " ids for " + std::to_string(n) + " Gaussians");
  GaussianSet out;
  out.sh_degree = g.sh_degree;
  out.resize(n);
  const size_t sh = n > 0 ? g.sh_coeffs.size() / n : 0;  // floats per Gaussian
  std::vector<bool> seen(n, false);
  for (size_t i = 0; i < n; ++i) {
    const size_t s = order[i];
    if (s >= n || seen[s]) throw Error("permuted: the order is not a permutation of the ids");
    seen[s] = true;
    std::copy_n(g.means.begin() + long(s * 3), 3, out.means.begin() + long(i * 3));
    std::copy_n(g.log_scales.begin() + long(s * 3), 3, out.log_scales.begin() + long(i * 3));
    std::copy_n(g.quats.begin() + long(s * 4), 4, out.quats.begin() + long(i * 4));
    out.opacity_logits[i] = g.opacity_logits[s];
    std::copy_n(g.sh_coeffs.begin() + long(s * sh), sh, out.sh_coeffs.begin() + long(i * sh));
  }
  return out;
}

}  // namespace gss
