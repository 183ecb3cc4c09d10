// Densification on the device (cl/densify.cl, lib/train/densify.cpp) against the float64 reference of
// gsplat's DefaultStrategy, on scenes whose statistics are crafted to exercise every rule, well away from
// the thresholds so float and double agree on every decision.
#include <catch2/catch.hpp>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>

#include "reference/densify_ref.h"
#include "support/device.h"
#include "support/scenes.h"
#include "train/densify.h"
#include "train/model.h"

using namespace gss;

namespace {

// Small deterministic generator for the crafted scenes (splitmix64).
struct Rng {
  uint64_t s;
  uint64_t next() {
    uint64_t z = (s += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
  }
  double uniform(double lo, double hi) { return lo + (hi - lo) * double(next() >> 11) * 0x1.0p-53; }
  uint32_t below(uint32_t k) { return uint32_t(next() % k); }
};

// scene_scale 2: grow below max scale 0.02, prune above 0.2 (after a reset).
constexpr float kSceneScale = 2.f;

struct HostModel {  // what a TrainableScene holds, on the host
  GaussianSet g;
  std::vector<float> moments[10];  // exp_avg, exp_avg_sq of means, quats, log_scales, opacity, sh
  std::vector<float> grad2d_sum;
  std::vector<uint32_t> grad2d_count;
  std::vector<float> screen_size_max;
};

// n Gaussians mixing every case: gradient low / high / never seen; max scale small (clone), medium
// (split, children kept), large (split children survive the scale prune), huge (pruned after a reset,
// children too); opacity normal or transparent (pruned); screen size small or above 0.15 (pruned by the
// screen-size rule when it applies).
HostModel crafted_model(size_t n, uint32_t seed, int sh_degree = 1) {
  Rng r{seed};
  HostModel h;
  h.g.sh_degree = sh_degree;
  h.g.resize(n);
  const size_t K3 = size_t(3) * sh_coeff_count(sh_degree);
  h.grad2d_sum.resize(n);
  h.grad2d_count.resize(n);
  h.screen_size_max.resize(n);
  const double bands[4][2] = {{0.002, 0.015}, {0.03, 0.15}, {0.22, 0.3}, {0.4, 0.8}};
  for (size_t i = 0; i < n; ++i) {
    for (int a = 0; a < 3; ++a) h.g.means[3 * i + a] = float(r.uniform(-3, 3));
    for (int a = 0; a < 4; ++a) h.g.quats[4 * i + a] = float(r.uniform(-1, 1));
    const uint32_t band = r.below(4);
    for (int a = 0; a < 3; ++a) h.g.log_scales[3 * i + a] = float(std::log(r.uniform(bands[band][0], bands[band][1])));
    h.g.opacity_logits[i] = float(r.below(7) == 0 ? r.uniform(-9, -6.5) : r.uniform(-3, 3));
    for (size_t c = 0; c < K3; ++c) h.g.sh_coeffs[K3 * i + c] = float(r.uniform(-1, 1));
    const uint32_t grad = r.below(5);  // 0, 1: low, 2, 3: high, 4: never seen
    const uint32_t count = grad == 4 ? 0u : 1u + r.below(20);
    const double avg = grad == 4 ? 0.0 : grad < 2 ? r.uniform(0.0, 1e-4) : r.uniform(4e-4, 3e-3);
    h.grad2d_count[i] = count;
    h.grad2d_sum[i] = float(avg * count);
    // Screen sizes away from both thresholds (0.05 splits, 0.15 prunes): narrow, wide, or very wide.
    const uint32_t screen = r.below(6);
    h.screen_size_max[i] =
        count == 0 ? 0.f : float(screen == 0 ? r.uniform(0.2, 0.9) : screen == 1 ? r.uniform(0.07, 0.12) : r.uniform(0.0, 0.04));
  }
  const size_t widths[5] = {3, 4, 3, 1, K3};
  for (int t = 0; t < 5; ++t)
    for (int k = 0; k < 2; ++k) {
      auto& v = h.moments[2 * t + k];
      v.resize(widths[t] * n);
      for (float& x : v) x = float(k == 0 ? r.uniform(-1e-3, 1e-3) : r.uniform(0, 1e-6));
    }
  return h;
}

std::vector<AdamState*> adam_states(TrainableScene& s) {
  return {&s.means_adam, &s.quats_adam, &s.log_scales_adam, &s.opacity_adam, &s.sh_adam};
}

TrainableScene upload(Context& ctx, const HostModel& h) {
  TrainableScene s = make_trainable_scene(ctx, h.g);
  auto states = adam_states(s);
  for (int t = 0; t < 5; ++t) {
    states[t]->exp_avg.upload(h.moments[2 * t]);
    states[t]->exp_avg_sq.upload(h.moments[2 * t + 1]);
  }
  s.grad2d_sum.upload(h.grad2d_sum);
  s.grad2d_count.upload(h.grad2d_count);
  s.screen_size_max.upload(h.screen_size_max);
  return s;
}

HostModel download(const TrainableScene& s) {
  HostModel h;
  h.g = download_gaussians(s);
  const size_t n = s.size(), K3 = size_t(3) * s.params.K();
  const size_t widths[5] = {3, 4, 3, 1, K3};
  auto states = adam_states(const_cast<TrainableScene&>(s));
  for (int t = 0; t < 5; ++t) {
    h.moments[2 * t] = states[t]->exp_avg.download<float>(widths[t] * n);
    h.moments[2 * t + 1] = states[t]->exp_avg_sq.download<float>(widths[t] * n);
  }
  h.grad2d_sum = s.grad2d_sum.download<float>(n);
  h.grad2d_count = s.grad2d_count.download<uint32_t>(n);
  h.screen_size_max = s.screen_size_max.download<float>(n);
  return h;
}

std::vector<double> dbl(const std::vector<float>& v) {
  return std::vector<double>(v.begin(), v.end());
}

ref::DensifyModel to_ref(const HostModel& h) {
  ref::DensifyModel m;
  ref::DensifyTensor* t[5] = {&m.means, &m.quats, &m.log_scales, &m.opacity, &m.sh};
  const std::vector<float>* p[5] = {&h.g.means, &h.g.quats, &h.g.log_scales, &h.g.opacity_logits, &h.g.sh_coeffs};
  m.sh.width = 3 * sh_coeff_count(h.g.sh_degree);
  for (int i = 0; i < 5; ++i) {
    t[i]->param = dbl(*p[i]);
    t[i]->exp_avg = dbl(h.moments[2 * i]);
    t[i]->exp_avg_sq = dbl(h.moments[2 * i + 1]);
  }
  m.grad2d_sum = dbl(h.grad2d_sum);
  m.grad2d_count = h.grad2d_count;
  m.screen_size_max = dbl(h.screen_size_max);
  return m;
}

// Every value the reference copies must come back bit-exact; computed ones (split children's means and
// log-scales) within `tol` absolute.
void check_against_ref(const HostModel& dev, const ref::DensifyModel& ref, double tol) {
  const ref::DensifyTensor* t[5] = {&ref.means, &ref.quats, &ref.log_scales, &ref.opacity, &ref.sh};
  const std::vector<float>* p[5] = {&dev.g.means, &dev.g.quats, &dev.g.log_scales, &dev.g.opacity_logits,
                                    &dev.g.sh_coeffs};
  const char* names[5] = {"means", "quats", "log_scales", "opacity", "sh"};
  for (int i = 0; i < 5; ++i) {
    INFO("tensor " << names[i]);
    REQUIRE(p[i]->size() == t[i]->param.size());
    const bool computed = i == 0 || i == 2;
    double worst = 0.0;
    size_t mismatches = 0;
    for (size_t j = 0; j < p[i]->size(); ++j) {
      const double d = std::abs(double((*p[i])[j]) - t[i]->param[j]);
      worst = std::max(worst, d);
      if (!computed && float(t[i]->param[j]) != (*p[i])[j]) ++mismatches;
    }
    CHECK(mismatches == 0);
    CHECK(worst <= (computed ? tol : 0.0));
    CHECK(dev.moments[2 * i] == std::vector<float>(t[i]->exp_avg.begin(), t[i]->exp_avg.end()));
    CHECK(dev.moments[2 * i + 1] == std::vector<float>(t[i]->exp_avg_sq.begin(), t[i]->exp_avg_sq.end()));
  }
  CHECK(dev.grad2d_sum == std::vector<float>(ref.size(), 0.f));
  CHECK(dev.grad2d_count == std::vector<uint32_t>(ref.size(), 0u));
  CHECK(dev.screen_size_max == std::vector<float>(ref.size(), 0.f));
}

bool same_bits(const HostModel& a, const HostModel& b) {
  auto eq = [](const auto& x, const auto& y) {
    return x.size() == y.size() && (x.empty() || std::memcmp(x.data(), y.data(), x.size() * sizeof(x[0])) == 0);
  };
  bool ok = eq(a.g.means, b.g.means) && eq(a.g.quats, b.g.quats) && eq(a.g.log_scales, b.g.log_scales) &&
            eq(a.g.opacity_logits, b.g.opacity_logits) && eq(a.g.sh_coeffs, b.g.sh_coeffs) &&
            eq(a.grad2d_sum, b.grad2d_sum) && eq(a.grad2d_count, b.grad2d_count) &&
            eq(a.screen_size_max, b.screen_size_max);
  for (int i = 0; i < 10; ++i) ok = ok && eq(a.moments[i], b.moments[i]);
  return ok;
}

uint64_t owner_bytes(Context& ctx, const std::string& owner) {
  for (const auto& h : ctx.ledger().holders(Residency::device))
    if (h.owner == owner) return h.bytes;
  return 0;
}

}  // namespace

TEST_CASE("densify refine matches the float64 gsplat reference", "[kernel][densify]") {
  Context& ctx = test::context();
  const size_t n = 2000;
  const uint32_t seed = 1234;
  const HostModel host = crafted_model(n, 77);
  // 600: grow and opacity prune only; 3100: the scale prune too; 3000: refine (no scale prune yet), then
  // the opacity reset. The screen-size prune: off (gsplat's default) or on until step 5000.
  for (const int scale2d_stop : {0, 5000})
  for (int step : {600, 3000, 3100}) {
    DYNAMIC_SECTION("step " << step << ", screen-size prune until " << scale2d_stop) {
      TrainableScene s = upload(ctx, host);
      DensifyConfig config;
      config.refine_scale2d_stop = scale2d_stop;
      const DensifyReport rep = densify_step(ctx, s, step, kSceneScale, config, seed);
      const std::vector<float> normals = densify_split_normals(ctx, uint32_t(n), step, seed).download<float>(6 * n);

      ref::DensifyModel m = to_ref(host);
      ref::DensifyRule rule;
      rule.scene_scale = kSceneScale;
      rule.prune_big = step > 3000;
      rule.screen_rules = step < scale2d_stop;
      if (rule.screen_rules) {
        // The rules do something here: wide candidates split instead of cloning, and (after the first
        // reset) very wide Gaussians are pruned.
        ref::DensifyModel with = m, without = m;
        ref::DensifyRule no_screen = rule;
        no_screen.screen_rules = false;
        const ref::DensifyCounts a = ref::refine(with, rule, dbl(normals)), b = ref::refine(without, no_screen, dbl(normals));
        CHECK(a.split > b.split + 50);
        CHECK(a.cloned + 50 < b.cloned);
        if (rule.prune_big) CHECK(a.pruned > b.pruned + 50);
      }
      const ref::DensifyCounts counts = ref::refine(m, rule, dbl(normals));
      if (step % 3000 == 0) ref::reset_opacity(m, 2 * 0.005);

      INFO("cloned " << rep.cloned << " split " << rep.split << " pruned " << rep.pruned << " -> " << rep.after);
      CHECK(rep.before == n);
      CHECK(rep.cloned == counts.cloned);
      CHECK(rep.split == counts.split);
      CHECK(rep.pruned == counts.pruned);
      REQUIRE(rep.after == m.size());
      REQUIRE(s.size() == m.size());
      // The crafted scene really exercises every rule.
      CHECK(rep.cloned > 100);
      CHECK(rep.split > 100);
      CHECK(rep.pruned > 100);
      HostModel dev = download(s);
      if (step % 3000 == 0) {
        // The reference's sigmoid/logit round trip is not bit-exact; compare the opacity with a tolerance
        // here and keep the exact check for everything else.
        const auto op = dbl(dev.g.opacity_logits);
        CHECK(test::max_rel_error(op, m.opacity.param, 1.0) < 1e-6);
        m.opacity.param = op;
      }
      check_against_ref(dev, m, 2e-6);
      CHECK(test::all_finite(dev.g.means));
      CHECK(test::all_finite(dev.g.log_scales));
      CHECK(owner_bytes(ctx, "densify scratch") == 0);
    }
  }
}

TEST_CASE("densify: the schedule's pause after a reset and the late prune", "[kernel][densify]") {
  DensifyConfig c;  // refine every 100 from 500 to 15000, reset every 3000
  CHECK(densify_due(3100, c));
  c.pause_after_reset = 150;
  CHECK_FALSE(densify_due(3100, c));  // 100 steps after the reset at 3000: paused
  CHECK(densify_due(3200, c));
  CHECK(densify_due(6000, c));  // the reset itself still happens
  CHECK_FALSE(densify_due(15100, c));
  c.late_prune = true;
  CHECK(densify_due(15100, c));
  CHECK_FALSE(densify_due(15150, c));

  // A late prune grows nothing and prunes as the refine's prune would with nothing to grow.
  Context& ctx = test::context();
  const size_t n = 2000;
  const HostModel host = crafted_model(n, 31);
  TrainableScene s = upload(ctx, host);
  const DensifyReport rep = densify_step(ctx, s, 15100, kSceneScale, c, 1);
  CHECK(rep.cloned == 0);
  CHECK(rep.split == 0);
  ref::DensifyModel m = to_ref(host);
  ref::DensifyRule rule;
  rule.scene_scale = kSceneScale;
  rule.prune_big = true;
  rule.max_gaussians = 1;  // a cap below the model: nothing grows
  const ref::DensifyCounts counts = ref::refine(m, rule, std::vector<double>(6 * n, 0.0));
  CHECK(rep.pruned == counts.pruned);
  CHECK(rep.pruned > 100);
  REQUIRE(s.size() == m.size());
  check_against_ref(download(s), m, 0.0);
}

TEST_CASE("densify: --max-gaussians grows only the largest mean gradients, ties by index", "[kernel][densify]") {
  Context& ctx = test::context();
  // Eight small Gaussians (so a grown one is cloned right after itself), none pruned. Mean 2D gradients
  // (count 1): candidates above 2e-4 are 0 (1e-3), 1 (5e-4), 2 (3e-3), 4 (3e-3, tie with 2), 5 (2e-3) and
  // 7 (5e-4, tie with 1); 3 is low, 6 never seen. By decreasing gradient, lower index first: 2 4 5 0 1 7.
  const size_t n = 8;
  HostModel h = crafted_model(n, 5);
  const float grads[n] = {1e-3f, 5e-4f, 3e-3f, 1e-4f, 3e-3f, 2e-3f, 0.f, 5e-4f};
  for (size_t i = 0; i < n; ++i) {
    for (int a = 0; a < 3; ++a) h.g.log_scales[3 * i + a] = std::log(0.005f);  // small: clone
    h.g.opacity_logits[i] = 1.f;
    h.g.means[3 * i] = float(i);  // identifies each row's origin after the refine
    h.grad2d_sum[i] = grads[i];
    h.grad2d_count[i] = grads[i] > 0.f ? 1u : 0u;
  }
  struct Case {
    uint32_t cap;
    std::vector<int> grown;
  };
  const Case cases[] = {{0, {0, 1, 2, 4, 5, 7}},   {100, {0, 1, 2, 4, 5, 7}}, {8 + 6, {0, 1, 2, 4, 5, 7}},
                        {8 + 5, {0, 1, 2, 4, 5}}, {8 + 3, {2, 4, 5}},        {8 + 1, {2}},
                        {8, {}},                  {5, {}}};
  for (const Case& c : cases) {
    DYNAMIC_SECTION("cap " << c.cap) {
      TrainableScene s = upload(ctx, h);
      DensifyConfig cfg;
      cfg.max_gaussians = c.cap;
      const DensifyReport rep = densify_step(ctx, s, 600, kSceneScale, cfg, 1);
      CHECK(rep.cloned == c.grown.size());
      CHECK(rep.split == 0);
      CHECK(rep.pruned == 0);
      REQUIRE(rep.after == n + c.grown.size());
      if (c.cap >= n) CHECK(rep.after <= c.cap);
      std::vector<float> expected_x;
      for (int i = 0; i < int(n); ++i) {
        expected_x.push_back(float(i));
        if (std::count(c.grown.begin(), c.grown.end(), i)) expected_x.push_back(float(i));
      }
      const HostModel dev = download(s);
      std::vector<float> x;
      for (size_t i = 0; i < s.size(); ++i) x.push_back(dev.g.means[3 * i]);
      CHECK(x == expected_x);
      CHECK(owner_bytes(ctx, "densify scratch") == 0);
      // The float64 reference applies the same rule.
      ref::DensifyModel m = to_ref(h);
      ref::DensifyRule rule;
      rule.scene_scale = kSceneScale;
      rule.max_gaussians = c.cap;
      ref::refine(m, rule, std::vector<double>(6 * n, 0.0));
      CHECK(dbl(x) == [&] {
        std::vector<double> rx;
        for (size_t i = 0; i < m.size(); ++i) rx.push_back(m.means.param[3 * i]);
        return rx;
      }());
    }
  }
}

TEST_CASE("densify: a capped refine of a crafted scene matches the float64 reference", "[kernel][densify]") {
  Context& ctx = test::context();
  const size_t n = 2000;
  const HostModel host = crafted_model(n, 77);
  const uint32_t cap = uint32_t(n) + 150;  // far fewer than the ~700 candidates
  TrainableScene s = upload(ctx, host);
  DensifyConfig cfg;
  cfg.max_gaussians = cap;
  const DensifyReport rep = densify_step(ctx, s, 600, kSceneScale, cfg, 3);
  const std::vector<float> normals = densify_split_normals(ctx, uint32_t(n), 600, 3).download<float>(6 * n);
  ref::DensifyModel m = to_ref(host);
  ref::DensifyRule rule;
  rule.scene_scale = kSceneScale;
  rule.max_gaussians = cap;
  const ref::DensifyCounts counts = ref::refine(m, rule, dbl(normals));
  CHECK(rep.cloned + rep.split == 150);
  CHECK(rep.cloned == counts.cloned);
  CHECK(rep.split == counts.split);
  CHECK(rep.pruned == counts.pruned);
  CHECK(rep.after <= cap);
  REQUIRE(s.size() == m.size());
  check_against_ref(download(s), m, 2e-6);
}

TEST_CASE("densify: the split normals are standard normal and depend on seed and step", "[kernel][densify]") {
  Context& ctx = test::context();
  const uint32_t n = 20000;
  const auto a = densify_split_normals(ctx, n, 600, 1).download<float>(6 * size_t(n));
  const auto b = densify_split_normals(ctx, n, 700, 1).download<float>(6 * size_t(n));
  const auto c = densify_split_normals(ctx, n, 600, 2).download<float>(6 * size_t(n));
  double mean = 0, var = 0;
  for (float x : a) mean += x;
  mean /= double(a.size());
  for (float x : a) var += (x - mean) * (x - mean);
  var /= double(a.size());
  CHECK(std::abs(mean) < 0.02);
  CHECK(std::abs(var - 1.0) < 0.03);
  CHECK(test::all_finite(a));
  size_t same_b = 0, same_c = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    same_b += a[i] == b[i];
    same_c += a[i] == c[i];
  }
  CHECK(same_b < 10);
  CHECK(same_c < 10);
}

TEST_CASE("densify: gradient statistics accumulate like the reference", "[kernel][densify]") {
  Context& ctx = test::context();
  const size_t n = 3000;
  HostModel host = crafted_model(n, 5);
  TrainableScene s = upload(ctx, host);
  Rng r{99};
  std::vector<float> v(2 * n);
  std::vector<int> radii(2 * n);
  for (float& x : v) x = float(r.uniform(-1e-4, 1e-4));
  for (size_t i = 0; i < n; ++i) {
    const bool visible = r.below(3) != 0;
    radii[2 * i] = visible ? int(1 + r.below(100)) : 0;
    radii[2 * i + 1] = visible ? int(1 + r.below(100)) : 0;
  }
  radii[0] = 5;  // one axis culled counts as not visible (gsplat: all radii > 0)
  radii[1] = 0;
  const Buffer bv = make_buffer(ctx, "test", v), br = make_buffer(ctx, "test", radii);
  accumulate_grad_stats(ctx, s, bv, br, 160, 120);
  accumulate_grad_stats(ctx, s, bv, br, 160, 120);
  ref::DensifyModel m = to_ref(host);
  ref::accumulate_grad_stats(m, dbl(v), radii, 160, 120);
  ref::accumulate_grad_stats(m, dbl(v), radii, 160, 120);
  CHECK(s.grad2d_count.download<uint32_t>(n) == m.grad2d_count);
  CHECK(test::max_rel_error(dbl(s.grad2d_sum.download<float>(n)), m.grad2d_sum, 1e-6) < 1e-5);
  CHECK(s.grad2d_count.download<uint32_t>(1)[0] == host.grad2d_count[0]);
  // The screen size is a max of ratios of small integers: the same float whatever the rounding path.
  CHECK(s.screen_size_max.download<float>(n) == std::vector<float>(m.screen_size_max.begin(), m.screen_size_max.end()));
  size_t raised = 0;
  for (size_t i = 0; i < n; ++i) raised += m.screen_size_max[i] > double(host.screen_size_max[i]);
  CHECK(raised > n / 3);  // the test's radii reach 100 / 160: most visible rows raise their maximum
}

TEST_CASE("densify: opacity reset clamps the logit and zeroes only the opacity moments", "[kernel][densify]") {
  Context& ctx = test::context();
  const size_t n = 1500;
  const HostModel host = crafted_model(n, 11);
  TrainableScene s = upload(ctx, host);
  DensifyConfig cfg;
  cfg.refine_start = 4000;  // step 3000 resets without refining
  const DensifyReport rep = densify_step(ctx, s, 3000, kSceneScale, cfg, 1);
  CHECK(rep.after == n);
  CHECK(rep.cloned + rep.split + rep.pruned == 0);
  const HostModel dev = download(s);
  const float cap = float(std::log(0.01 / 0.99));
  size_t capped = 0;
  for (size_t i = 0; i < n; ++i) {
    const float l = host.g.opacity_logits[i];
    if (l > cap) {
      ++capped;
      CHECK(dev.g.opacity_logits[i] == cap);
    } else {
      CHECK(dev.g.opacity_logits[i] == l);  // untouched below the cap, bit for bit
    }
  }
  CHECK(capped > n / 2);
  CHECK(dev.moments[6] == std::vector<float>(n, 0.f));
  CHECK(dev.moments[7] == std::vector<float>(n, 0.f));
  for (int i : {0, 1, 2, 3, 4, 5, 8, 9}) CHECK(dev.moments[i] == host.moments[i]);
  CHECK(dev.g.means == host.g.means);
  CHECK(dev.g.sh_coeffs == host.g.sh_coeffs);
  CHECK(dev.grad2d_sum == host.grad2d_sum);  // statistics only restart after a refine
}

TEST_CASE("densify: Gaussians never seen are not grown and stay finite", "[kernel][densify]") {
  Context& ctx = test::context();
  HostModel host = crafted_model(1000, 21);
  std::fill(host.grad2d_sum.begin(), host.grad2d_sum.end(), 0.f);
  std::fill(host.grad2d_count.begin(), host.grad2d_count.end(), 0u);
  TrainableScene s = upload(ctx, host);
  const DensifyReport rep = densify_step(ctx, s, 600, kSceneScale, DensifyConfig{}, 3);
  CHECK(rep.cloned == 0);
  CHECK(rep.split == 0);
  CHECK(rep.pruned > 0);  // transparent ones still go
  CHECK(rep.after == 1000 - rep.pruned);
  const HostModel dev = download(s);
  CHECK(test::all_finite(dev.g.means));
  CHECK(test::all_finite(dev.g.log_scales));
  CHECK(test::all_finite(dev.g.opacity_logits));
  CHECK(test::all_finite(dev.g.quats));
  CHECK(test::all_finite(dev.g.sh_coeffs));
}

TEST_CASE("densify: steps outside the refine and reset schedule leave every buffer untouched", "[kernel][densify]") {
  Context& ctx = test::context();
  const HostModel host = crafted_model(800, 31);
  TrainableScene s = upload(ctx, host);
  const cl_mem means_before = s.params.means.mem();
  // 550: not a refine step; 500: the window is open-ended at refine_start; 400: before it; 15000 and
  // 18000: at or past refine_stop (no reset either, although both are multiples of reset_every).
  for (int step : {1, 550, 500, 400, 15000, 18000}) {
    const DensifyReport rep = densify_step(ctx, s, step, kSceneScale, DensifyConfig{}, 9);
    CHECK(rep.after == 800);
    CHECK(rep.cloned + rep.split + rep.pruned == 0);
  }
  CHECK(s.params.means.mem() == means_before);
  CHECK(same_bits(download(s), host));
  CHECK_THROWS_AS(densify_step(ctx, s, 0, kSceneScale, DensifyConfig{}, 9), Error);
  CHECK_THROWS_AS(densify_step(ctx, s, 600, 0.f, DensifyConfig{}, 9), Error);
}

TEST_CASE("densify: two runs are bit-identical", "[kernel][densify]") {
  Context& ctx = test::context();
  const HostModel host = crafted_model(2000, 41, 3);
  HostModel out[2];
  for (int run = 0; run < 2; ++run) {
    TrainableScene s = upload(ctx, host);
    densify_step(ctx, s, 3100, kSceneScale, DensifyConfig{}, 7);
    densify_step(ctx, s, 3200, kSceneScale, DensifyConfig{}, 7);  // statistics zero now: prune only
    out[run] = download(s);
  }
  CHECK(same_bits(out[0], out[1]));
}

TEST_CASE("densify: empty scenes and everything pruned", "[kernel][densify]") {
  Context& ctx = test::context();
  SECTION("N = 0") {
    TrainableScene s = upload(ctx, crafted_model(0, 1));
    const Buffer none(ctx, "test", 0);
    accumulate_grad_stats(ctx, s, none, none, 64, 48);
    for (int step : {600, 3000, 3100}) {
      const DensifyReport rep = densify_step(ctx, s, step, kSceneScale, DensifyConfig{}, 1);
      CHECK(rep.before == 0);
      CHECK(rep.after == 0);
    }
    CHECK(s.size() == 0);
  }
  SECTION("all transparent") {
    HostModel host = crafted_model(700, 2);
    std::fill(host.g.opacity_logits.begin(), host.g.opacity_logits.end(), -10.f);
    TrainableScene s = upload(ctx, host);
    const DensifyReport rep = densify_step(ctx, s, 600, kSceneScale, DensifyConfig{}, 1);
    CHECK(rep.after == 0);
    CHECK(rep.pruned == 700 + rep.cloned + rep.split);
    CHECK(rep.cloned > 0);
    CHECK(s.size() == 0);
    CHECK(s.params.means.bytes() == 0);
    CHECK(s.sh_adam.exp_avg_sq.bytes() == 0);
    CHECK(s.grad2d_count.bytes() == 0);
    CHECK(download_gaussians(s).size() == 0);
    // The empty model keeps working.
    CHECK(densify_step(ctx, s, 3000, kSceneScale, DensifyConfig{}, 1).after == 0);
  }
}

// Not run by default: the cost of one refine on a larger model (./test_kernels "[.densify-bench]").
TEST_CASE("densify: refine timing", "[.densify-bench]") {
  Context& ctx = test::context();
  const HostModel host = crafted_model(300000, 51, 3);
  for (int run = 0; run < 2; ++run) {  // the first run also loads the program
    TrainableScene s = upload(ctx, host);
    ctx.finish();
    const auto t0 = std::chrono::steady_clock::now();
    const DensifyReport rep = densify_step(ctx, s, 3100, kSceneScale, DensifyConfig{}, 7);
    ctx.finish();
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    WARN("refine of " << rep.before << " -> " << rep.after << " Gaussians (SH degree 3): " << ms << " ms");
  }
}
