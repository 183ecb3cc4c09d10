// Dense device Adam (cl/adam.cl) against the float64 reference, plus the edge cases the training loop
// relies on: eps = 1e-15 with vanishing moments, empty tensors, zero gradients and determinism; the
// compact-gradient form (adam_step_slots) against the dense one.
#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <random>

#include "optim/adam.h"
#include "reference/adam_ref.h"
#include "support/device.h"
#include "support/scenes.h"

using namespace gss;

namespace {

// grad(step, out) fills the gradient of a 1-based step.
using GradFn = std::function<void(int, std::vector<float>&)>;

struct DeviceRun {
  std::vector<float> param, exp_avg, exp_avg_sq;
};

DeviceRun run_device(const std::vector<float>& p0, const GradFn& grad, int steps, const AdamParams& ap) {
  Context& ctx = test::context();
  const size_t n = p0.size();
  Buffer param = make_buffer(ctx, "test", p0);
  AdamState st = make_adam_state(ctx, n, "test");
  Buffer g(ctx, "test", n * sizeof(float));
  std::vector<float> gh(n);
  for (int t = 1; t <= steps; ++t) {
    grad(t, gh);
    if (n) g.upload(gh);  // blocking, and ordered after the previous step on the compute queue
    adam_step(ctx, param, st.exp_avg, st.exp_avg_sq, g, n, ap, t);
  }
  ctx.finish();
  return {param.download<float>(n), st.exp_avg.download<float>(n), st.exp_avg_sq.download<float>(n)};
}

struct RefRun {
  std::vector<double> param, exp_avg, exp_avg_sq;
  std::vector<double> peak;  // max |param| over the start and every step
};

// The same float gradients in double; the betas are taken as the floats the device sees, so the two
// differ only by float rounding.
RefRun run_ref(const std::vector<float>& p0, const GradFn& grad, int steps, const AdamParams& ap) {
  const size_t n = p0.size();
  RefRun r{test::to_double(p0), std::vector<double>(n, 0.0), std::vector<double>(n, 0.0), {}};
  for (const double p : r.param) r.peak.push_back(std::abs(p));
  const ref::Adam a{ap.lr, ap.beta1, ap.beta2, ap.eps};
  std::vector<float> gh(n);
  for (int t = 1; t <= steps; ++t) {
    grad(t, gh);
    ref::adam_step(r.param, r.exp_avg, r.exp_avg_sq, test::to_double(gh), a, t);
    for (size_t i = 0; i < n; ++i) r.peak[i] = std::max(r.peak[i], std::abs(r.param[i]));
  }
  return r;
}

// max_i |dev_i - ref_i| / max(peak_i, 1e-2), peak_i = the largest |p_i| along the reference run. Float
// rounding of p accumulates at the ulp of the values it passes through, so a parameter that wanders out to
// 0.9 and ends near 0 is judged against 0.9, not against its final value.
double param_rel_error(const std::vector<float>& dev, const RefRun& r) {
  double worst = 0;
  for (size_t i = 0; i < r.param.size(); ++i)
    worst = std::max(worst, std::abs(double(dev[i]) - r.param[i]) / std::max(r.peak[i], 1e-2));
  return worst;
}

bool same_bits(const std::vector<float>& a, const std::vector<float>& b) {
  return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0);
}

// About one row in `every` visible, in a shuffled compact order (the slots must not depend on the cull's).
std::vector<uint32_t> shuffled_visible(size_t rows, uint32_t every, std::mt19937& rng) {
  std::vector<uint32_t> visible;
  for (uint32_t r = 0; r < rows; ++r)
    if (rng() % every == 0) visible.push_back(r);
  std::shuffle(visible.begin(), visible.end(), rng);
  return visible;
}

// Random gradients over a wide range of magnitudes, with zero stretches per element (a Gaussian out of
// view for a while) and whole steps of zeros.
GradFn mixed_gradients(size_t n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> log_mag(-6.f, 2.f);
  std::vector<float> mag(n);
  std::vector<int> period(n), phase(n);
  for (size_t i = 0; i < n; ++i) {
    mag[i] = std::pow(10.f, log_mag(rng));
    period[i] = 3 + int(rng() % 40);
    phase[i] = int(rng() % 97);
  }
  return [=](int t, std::vector<float>& g) {
    const std::vector<float> z = test::random_normal(n, seed * 1000u + uint32_t(t));
    for (size_t i = 0; i < n; ++i) {
      const bool idle = ((t + phase[i]) / period[i]) % 3 == 0 || (t > 60 && t <= 90);
      g[i] = idle ? 0.f : mag[i] * z[i];
    }
  };
}

}  // namespace

TEST_CASE("adam_step matches the float64 reference over 200 steps", "[kernel]") {
  const size_t n = 10007;  // not a multiple of any work-group size
  const std::vector<float> p0 = test::random_normal(n, 3);
  const GradFn grad = mixed_gradients(n, 11);
  for (const float lr : {1e-3f, 5e-2f}) {
    DYNAMIC_SECTION("lr " << lr) {
      const AdamParams ap{lr};
      const DeviceRun d = run_device(p0, grad, 200, ap);
      const RefRun r = run_ref(p0, grad, 200, ap);
      CHECK(test::all_finite(d.param));
      CHECK(param_rel_error(d.param, r) < 1e-5);
      CHECK(test::rel_error(test::to_double(d.param), r.param) < 1e-6);
      CHECK(test::rel_error(test::to_double(d.exp_avg), r.exp_avg) < 1e-5);
      CHECK(test::rel_error(test::to_double(d.exp_avg_sq), r.exp_avg_sq) < 1e-5);
    }
  }
}

TEST_CASE("adam_step with eps = 1e-15 stays finite as the moments vanish", "[kernel]") {
  const size_t n = 513;
  const std::vector<float> p0 = test::random_normal(n, 5);
  const AdamParams ap{1e-2f};  // eps = 1e-15, the recipe's value

  SECTION("a few real gradients, then thousands of zero steps") {
    // m decays as 0.9^k and reaches float underflow long before v (0.999^k) does.
    const GradFn grad = [&](int t, std::vector<float>& g) {
      if (t <= 5) {
        g = test::random_normal(n, 100u + uint32_t(t));
      } else {
        std::fill(g.begin(), g.end(), 0.f);
      }
    };
    const int steps = 3000;
    const DeviceRun d = run_device(p0, grad, steps, ap);
    const RefRun r = run_ref(p0, grad, steps, ap);
    CHECK(test::all_finite(d.param));
    CHECK(test::all_finite(d.exp_avg));
    CHECK(test::all_finite(d.exp_avg_sq));
    CHECK(param_rel_error(d.param, r) < 1e-5);
  }

  SECTION("gradients of 1e-30 (g^2 underflows in float)") {
    const GradFn grad = [&](int t, std::vector<float>& g) {
      for (size_t i = 0; i < n; ++i) g[i] = ((i + size_t(t)) % 2 ? 1e-30f : -1e-30f) * float(1 + i % 7);
    };
    const DeviceRun d = run_device(p0, grad, 300, ap);
    const RefRun r = run_ref(p0, grad, 300, ap);
    CHECK(test::all_finite(d.param));
    CHECK(test::all_finite(d.exp_avg));
    CHECK(test::all_finite(d.exp_avg_sq));
    // With v ~ 0 the step is ~ lr * m / eps ~ 1e-17: the parameters barely move, on both sides.
    CHECK(param_rel_error(d.param, r) < 1e-5);
  }

  SECTION("large gradients after a long zero stretch") {
    const GradFn grad = [&](int t, std::vector<float>& g) {
      if (t < 400) {
        std::fill(g.begin(), g.end(), 0.f);
      } else {
        g = test::random_normal(n, 200u + uint32_t(t));
        for (float& x : g) x *= 1e3f;
      }
    };
    const DeviceRun d = run_device(p0, grad, 420, ap);
    const RefRun r = run_ref(p0, grad, 420, ap);
    CHECK(test::all_finite(d.param));
    CHECK(param_rel_error(d.param, r) < 1e-5);
  }
}

TEST_CASE("adam_step with count = 0", "[kernel]") {
  Context& ctx = test::context();
  const AdamParams ap{1e-3f};
  SECTION("empty buffers") {
    Buffer param(ctx, "test", 0), g(ctx, "test", 0);
    AdamState st = make_adam_state(ctx, 0, "test");
    CHECK(st.exp_avg.bytes() == 0);
    REQUIRE_NOTHROW(adam_step(ctx, param, st.exp_avg, st.exp_avg_sq, g, 0, ap, 1));
    ctx.finish();
  }
  SECTION("non-empty buffers are left untouched") {
    const std::vector<float> p0 = test::random_normal(64, 1), g0 = test::random_normal(64, 2);
    Buffer param = make_buffer(ctx, "test", p0);
    const Buffer g = make_buffer(ctx, "test", g0);
    AdamState st = make_adam_state(ctx, 64, "test");
    adam_step(ctx, param, st.exp_avg, st.exp_avg_sq, g, 0, ap, 1);
    CHECK(same_bits(param.download<float>(64), p0));
    CHECK(same_bits(st.exp_avg.download<float>(64), std::vector<float>(64, 0.f)));
  }
}

TEST_CASE("adam_step is bit-identical across repeated runs", "[kernel]") {
  const size_t n = 4099;
  const std::vector<float> p0 = test::random_normal(n, 8);
  const GradFn grad = mixed_gradients(n, 21);
  const AdamParams ap{5e-3f};
  const DeviceRun a = run_device(p0, grad, 50, ap);
  const DeviceRun b = run_device(p0, grad, 50, ap);
  CHECK(same_bits(a.param, b.param));
  CHECK(same_bits(a.exp_avg, b.exp_avg));
  CHECK(same_bits(a.exp_avg_sq, b.exp_avg_sq));
}

TEST_CASE("adam_step_slots gives adam_step's bits on the scattered gradient, for every width", "[kernel]") {
  Context& ctx = test::context();
  const size_t rows = 1031;  // rows * width is never a multiple of 16: the last work-item's partial group
  const AdamParams ap{5e-3f};
  // Work-items take 16 elements: of widths 1 to 5 and 16 rows spanning one (width 1) to several groups.
  // One row in `every` is visible: with 3 most groups of 16 read some gradient, with 40 most read none.
  for (const uint32_t width : {1u, 3u, 4u, 5u, 16u})
    for (const uint32_t every : {3u, 40u}) {
      const size_t n = rows * width;
      const std::vector<float> p0 = test::random_normal(n, 40 + width);
      Buffer dense_param = make_buffer(ctx, "test", p0), slot_param = make_buffer(ctx, "test", p0);
      AdamState dense = make_adam_state(ctx, n, "test"), slots = make_adam_state(ctx, n, "test");
      std::mt19937 rng(width * 100 + every);
      for (int t = 1; t <= 6; ++t) {
        std::vector<int> slot(rows, -1);
        const std::vector<uint32_t> visible = shuffled_visible(rows, every, rng);
        const std::vector<float> compact = test::random_normal(std::max<size_t>(visible.size(), 1) * width, 100 + t);
        std::vector<float> scattered(n, 0.f);
        for (size_t s = 0; s < visible.size(); ++s) {
          slot[visible[s]] = int(s);
          for (uint32_t c = 0; c < width; ++c) scattered[visible[s] * width + c] = compact[s * width + c];
        }
        Buffer g_dense = make_buffer(ctx, "test", scattered), g_compact = make_buffer(ctx, "test", compact);
        Buffer slot_buffer = make_buffer(ctx, "test", slot);
        adam_step(ctx, dense_param, dense.exp_avg, dense.exp_avg_sq, g_dense, n, ap, t);
        adam_step_slots(ctx, slot_param, slots.exp_avg, slots.exp_avg_sq, g_compact, slot_buffer, rows, width, ap, t);
        ctx.finish();
      }
      CAPTURE(width, every);
      CHECK(same_bits(slot_param.download<float>(n), dense_param.download<float>(n)));
      CHECK(same_bits(slots.exp_avg.download<float>(n), dense.exp_avg.download<float>(n)));
      CHECK(same_bits(slots.exp_avg_sq.download<float>(n), dense.exp_avg_sq.download<float>(n)));
    }
}

TEST_CASE("adam_geometry_slots gives adam_step_slots' bits on the means and the log-scales", "[kernel]") {
  Context& ctx = test::context();
  // 16 rows a work-item: 1031 leaves a partial last group; one row in `every` visible.
  for (const size_t rows : {size_t(1031), size_t(1024), size_t(7)})
    for (const uint32_t every : {3u, 40u}) {
      const size_t n = rows * 3;
      const std::vector<float> means0 = test::random_normal(n, 50), scales0 = test::random_normal(n, 51);
      Buffer means_ref = make_buffer(ctx, "test", means0), means = make_buffer(ctx, "test", means0);
      Buffer scales_ref = make_buffer(ctx, "test", scales0), scales = make_buffer(ctx, "test", scales0);
      AdamState means_ref_adam = make_adam_state(ctx, n, "test"), means_adam = make_adam_state(ctx, n, "test");
      AdamState scales_ref_adam = make_adam_state(ctx, n, "test"), scales_adam = make_adam_state(ctx, n, "test");
      std::mt19937 rng(uint32_t(rows) * 10 + every);
      for (int t = 1; t <= 5; ++t) {
        std::vector<int> slot(rows, -1);
        const std::vector<uint32_t> visible = shuffled_visible(rows, every, rng);
        for (size_t s = 0; s < visible.size(); ++s) slot[visible[s]] = int(s);
        const size_t m = std::max<size_t>(visible.size(), 1) * 3;
        Buffer v_means = make_buffer(ctx, "test", test::random_normal(m, 200 + t));
        Buffer v_scales = make_buffer(ctx, "test", test::random_normal(m, 300 + t));
        Buffer slot_buffer = make_buffer(ctx, "test", slot);
        const AdamParams means_p{1.6e-4f * float(t)}, scales_p{5e-3f};  // their own rates (the means' decays)
        adam_step_slots(ctx, means_ref, means_ref_adam.exp_avg, means_ref_adam.exp_avg_sq, v_means, slot_buffer, rows,
                        3, means_p, t);
        adam_step_slots(ctx, scales_ref, scales_ref_adam.exp_avg, scales_ref_adam.exp_avg_sq, v_scales, slot_buffer,
                        rows, 3, scales_p, t);
        adam_geometry_slots(ctx, SlotTensor{means, means_adam, v_means, means_p},
                            SlotTensor{scales, scales_adam, v_scales, scales_p}, slot_buffer, rows, t, nullptr);
        ctx.finish();
      }
      CAPTURE(rows, every);
      CHECK(same_bits(means.download<float>(n), means_ref.download<float>(n)));
      CHECK(same_bits(means_adam.exp_avg.download<float>(n), means_ref_adam.exp_avg.download<float>(n)));
      CHECK(same_bits(means_adam.exp_avg_sq.download<float>(n), means_ref_adam.exp_avg_sq.download<float>(n)));
      CHECK(same_bits(scales.download<float>(n), scales_ref.download<float>(n)));
      CHECK(same_bits(scales_adam.exp_avg.download<float>(n), scales_ref_adam.exp_avg.download<float>(n)));
      CHECK(same_bits(scales_adam.exp_avg_sq.download<float>(n), scales_ref_adam.exp_avg_sq.download<float>(n)));
    }
}

TEST_CASE("adam_step with zero gradient and zero moments leaves the parameter unchanged", "[kernel]") {
  // What makes a deferred (skipped) update equivalent to a dense one for never-touched Gaussians. With the
  // smallest eps, eps sqrt(1 - b2^t) rounds to 0 in float: adam_eps_hat keeps it a normal float, else
  // 0 / 0 would be NaN.
  const float eps = GENERATE(1e-15f, std::numeric_limits<float>::denorm_min());
  CAPTURE(eps);
  Context& ctx = test::context();
  std::vector<float> p0 = test::random_normal(1000, 4);
  p0[0] = 0.f;
  p0[1] = -0.f;
  p0[2] = 1e-30f;
  p0[3] = std::numeric_limits<float>::max();
  p0[4] = -std::numeric_limits<float>::min();
  p0[5] = 12345.678f;
  Buffer param = make_buffer(ctx, "test", p0);
  AdamState st = make_adam_state(ctx, p0.size(), "test");
  Buffer g(ctx, "test", p0.size() * sizeof(float));
  g.fill_zero();
  AdamParams ap{1.f};
  ap.eps = eps;
  for (const int step : {1, 2, 7, 1000, 100000})
    adam_step(ctx, param, st.exp_avg, st.exp_avg_sq, g, p0.size(), ap, step);
  CHECK(same_bits(param.download<float>(p0.size()), p0));
  CHECK(same_bits(st.exp_avg.download<float>(p0.size()), std::vector<float>(p0.size(), 0.f)));
  CHECK(same_bits(st.exp_avg_sq.download<float>(p0.size()), std::vector<float>(p0.size(), 0.f)));
}

TEST_CASE("adam_step's first step moves each parameter by about lr * sign(g)", "[kernel]") {
  // Step 1: m / bc1 = g and sqrt(v) / sqrt(bc2) = |g|, so p -= lr * g / (|g| + eps).
  Context& ctx = test::context();
  const std::vector<float> p0 = {1.f, -2.f, 0.5f, 3.f};
  const std::vector<float> g0 = {0.25f, -4.f, 1e-3f, 0.f};
  Buffer param = make_buffer(ctx, "test", p0);
  const Buffer g = make_buffer(ctx, "test", g0);
  AdamState st = make_adam_state(ctx, 4, "test");
  adam_step(ctx, param, st.exp_avg, st.exp_avg_sq, g, 4, AdamParams{0.1f}, 1);
  const std::vector<float> p = param.download<float>(4);
  CHECK(p[0] == Approx(0.9f).epsilon(1e-6));
  CHECK(p[1] == Approx(-1.9f).epsilon(1e-6));
  CHECK(p[2] == Approx(0.4f).epsilon(1e-6));
  CHECK(p[3] == 3.f);
}

TEST_CASE("adam_step's second learning rate applies to the tail of each period", "[kernel]") {
  // [N, K, 3] like SH: the first 3 floats of every 3K use lr, the others tail_lr. A work-item's 16
  // elements span several periods (K = 2) or part of one (K = 16, and 9: 27 floats, groups straddle);
  // N * 3K is no multiple of 16, so the last group is partial.
  const uint32_t period = GENERATE(6u, 16u, 27u, 48u);
  CAPTURE(period);
  Context& ctx = test::context();
  const size_t n = period * 37;
  const std::vector<float> p0 = test::random_normal(n, 3), g0 = test::random_normal(n, 4);
  AdamParams ap{0.01f};
  ap.period = period;
  ap.head = 3;
  ap.tail_lr = 0.0005f;
  Buffer param = make_buffer(ctx, "test", p0);
  const Buffer g = make_buffer(ctx, "test", g0);
  AdamState st = make_adam_state(ctx, n, "test");
  adam_step(ctx, param, st.exp_avg, st.exp_avg_sq, g, n, ap, 1);
  const std::vector<float> p = param.download<float>(n);
  for (size_t i = 0; i < n; ++i) {
    std::vector<double> rp = {p0[i]}, m = {0}, v = {0};
    ref::adam_step(rp, m, v, {g0[i]}, ref::Adam{i % period < 3 ? ap.lr : ap.tail_lr}, 1);
    CHECK(std::abs(p[i] - rp[0]) <= 1e-6 * std::max(1.0, std::abs(rp[0])));
  }
}

TEST_CASE("adam_step rejects bad arguments", "[kernel]") {
  Context& ctx = test::context();
  Buffer param(ctx, "test", 16), g(ctx, "test", 16);
  AdamState st = make_adam_state(ctx, 4, "test");
  CHECK_THROWS_AS(adam_step(ctx, param, st.exp_avg, st.exp_avg_sq, g, 4, AdamParams{1e-3f}, 0), Error);
  CHECK_THROWS_AS(adam_step(ctx, param, st.exp_avg, st.exp_avg_sq, g, 5, AdamParams{1e-3f}, 1), Error);
}

TEST_CASE("reference Adam: closed-form first step and zero gradients", "[reference]") {
  const ref::Adam a{0.1};
  std::vector<double> p = {1.0, -2.0, 0.0}, m(3, 0.0), v(3, 0.0);
  ref::adam_step(p, m, v, {0.5, -3.0, 0.0}, a, 1);
  CHECK(p[0] == Approx(0.9).epsilon(1e-12));
  CHECK(p[1] == Approx(-1.9).epsilon(1e-12));
  CHECK(p[2] == 0.0);
  CHECK(m[0] == Approx(0.05));
  CHECK(v[1] == Approx(0.009));
  // Zero gradients afterwards: m and v decay geometrically, the parameter keeps moving the same way.
  const double p0 = p[0];
  ref::adam_step(p, m, v, {0.0, 0.0, 0.0}, a, 2);
  CHECK(m[0] == Approx(0.045));
  CHECK(v[0] == Approx(0.999 * 0.00025));
  CHECK(p[0] < p0);
  CHECK(p[2] == 0.0);
}
