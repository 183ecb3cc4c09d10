// The initial Gaussians' Morton order (train/spatial_order.h): a permutation, sorted by the code, local
// (the first eighth of a cube's points is one octant), stable for equal codes, non-finite means last, and
// the permutation of every attribute.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numeric>
#include <random>
#include <vector>

#include "gsscale/errors.h"
#include "train/spatial_order.h"

namespace {

std::vector<float> random_means(size_t n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-2.f, 3.f);
  std::vector<float> m(n * 3);
  for (float& v : m) v = u(rng);
  return m;
}

}  // namespace

TEST_CASE("spatial order: a permutation in which every octant is one run", "[train]") {
  const size_t n = 4096;
  const std::vector<float> means = random_means(n, 3);
  const std::vector<uint32_t> order = gss::morton_order(means);
  REQUIRE(order.size() == n);
  std::vector<uint32_t> sorted = order;
  std::sort(sorted.begin(), sorted.end());
  std::vector<uint32_t> ids(n);
  std::iota(ids.begin(), ids.end(), 0u);
  CHECK(sorted == ids);
  // The top bits of the code are the octant of the bounding box (x lowest), so the order visits the
  // octants one after another: the octant index never decreases along it.
  float lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
  for (size_t i = 0; i < n; ++i)
    for (int a = 0; a < 3; ++a) lo[a] = std::min(lo[a], means[i * 3 + a]), hi[a] = std::max(hi[a], means[i * 3 + a]);
  int last = -1, changes = 0;
  for (uint32_t id : order) {
    int octant = 0;
    for (int a = 0; a < 3; ++a)
      if ((double(means[id * 3 + a]) - lo[a]) / (double(hi[a]) - lo[a]) * (1 << 21) >= (1 << 20)) octant |= 1 << a;
    CHECK(octant >= last);
    changes += octant != last;
    last = octant;
  }
  CHECK(changes == 8);
  // Neighbours in the order are close: the mean step between consecutive points is a small fraction of
  // the step between consecutive points of the input order (about the box's size).
  auto mean_step = [&](const std::vector<uint32_t>& o) {
    double s = 0;
    for (size_t i = 1; i < n; ++i) {
      double d = 0;
      for (int a = 0; a < 3; ++a) d += std::pow(double(means[o[i] * 3 + a]) - means[o[i - 1] * 3 + a], 2);
      s += std::sqrt(d);
    }
    return s / double(n - 1);
  };
  CHECK(mean_step(order) < 0.2 * mean_step(ids));  // 0.12 here; about 1.3 neighbour spacings a step
}

TEST_CASE("spatial order: equal codes keep id order, non-finite means go last, same input same order", "[train]") {
  std::vector<float> means = {1, 1, 1, 0, 0, 0, NAN, 0, 0, 1, 1, 1, 0, 0, 0, 0.5f, INFINITY, 0, 1, 1, 1};
  const std::vector<uint32_t> order = gss::morton_order(means);
  CHECK(order == std::vector<uint32_t>{1, 4, 0, 3, 6, 2, 5});
  CHECK(gss::morton_order(means) == order);
  CHECK(gss::morton_order({}).empty());
  CHECK(gss::morton_order({2.f, 2.f, 2.f}) == std::vector<uint32_t>{0});  // a box of size 0
  CHECK_THROWS_AS(gss::morton_order({1.f, 2.f}), gss::Error);
}

TEST_CASE("spatial order: permuted moves every attribute of a Gaussian together", "[train]") {
  gss::GaussianSet g;
  g.sh_degree = 1;
  const size_t n = 5;
  g.resize(n);
  for (size_t i = 0; i < n; ++i) {
    for (int k = 0; k < 3; ++k) g.means[i * 3 + k] = float(i * 10 + k), g.log_scales[i * 3 + k] = float(-float(i) - k);
    for (int k = 0; k < 4; ++k) g.quats[i * 4 + k] = float(i + 0.25 * k);
    g.opacity_logits[i] = float(i) * 0.5f;
    for (int k = 0; k < 12; ++k) g.sh_coeffs[i * 12 + k] = float(i * 100 + k);
  }
  const std::vector<uint32_t> order = {3, 0, 4, 1, 2};
  const gss::GaussianSet p = gss::permuted(g, order);
  REQUIRE(p.size() == n);
  CHECK(p.sh_degree == 1);
  for (size_t i = 0; i < n; ++i) {
    const size_t s = order[i];
    for (int k = 0; k < 3; ++k) CHECK(p.means[i * 3 + k] == g.means[s * 3 + k]);
    for (int k = 0; k < 3; ++k) CHECK(p.log_scales[i * 3 + k] == g.log_scales[s * 3 + k]);
    for (int k = 0; k < 4; ++k) CHECK(p.quats[i * 4 + k] == g.quats[s * 4 + k]);
    CHECK(p.opacity_logits[i] == g.opacity_logits[s]);
    for (int k = 0; k < 12; ++k) CHECK(p.sh_coeffs[i * 12 + k] == g.sh_coeffs[s * 12 + k]);
  }
  CHECK_THROWS_AS(gss::permuted(g, {0, 1, 2, 3}), gss::Error);
  CHECK_THROWS_AS(gss::permuted(g, {0, 1, 2, 3, 3}), gss::Error);
  CHECK_THROWS_AS(gss::permuted(g, {0, 1, 2, 3, 5}), gss::Error);
}
