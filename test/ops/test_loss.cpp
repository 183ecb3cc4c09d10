// Loss kernels (cl/loss.cl) against the float64 reference: values, gradient, degenerate images, and
// bit-identical reruns.
// The float64 reference is checked first (closed forms, central differences), then the device
// against the reference.
#include <catch2/catch.hpp>

#include <chrono>
#include <cmath>
#include <cstring>
#include <random>
#include <vector>

#include "reference/loss_ref.h"
#include "support/device.h"
#include "support/finite_diff.h"
#include "support/scenes.h"
#include "train/loss.h"

// The reference itself: closed forms and central differences.
namespace {

std::vector<double> random_image64(int width, int height, unsigned seed) {
  return gss::test::to_double(gss::test::random_image(width, height, seed));
}

// Mass of the normalized 1D sigma-1.5 window that falls inside [0, n) around index i.
double mass_inside(int i, int n) {
  double g[11], sum = 0;
  for (int k = 0; k < 11; ++k) {
    g[k] = std::exp(-double((k - 5) * (k - 5)) / 4.5);
    sum += g[k];
  }
  double m = 0;
  for (int k = 0; k < 11; ++k)
    if (i + k - 5 >= 0 && i + k - 5 < n) m += g[k] / sum;
  return m;
}

}  // namespace

TEST_CASE("loss_ref gradient matches central differences", "[reference]") {
  const int w = 13, h = 9;
  std::vector<double> x = random_image64(w, h, 1);
  const std::vector<double> y = random_image64(w, h, 2);
  for (double lambda : {0.2, 1.0, 0.0}) {
    // Keep every |x - y| well clear of the L1 kink relative to the step.
    const gss::ref::Loss analytic = gss::ref::image_loss(x, y, w, h, lambda, true);
    const std::vector<double> numeric = gss::test::central_differences(
        x, [&] { return gss::ref::image_loss(x, y, w, h, lambda, false).loss; }, 1e-6);
    INFO("lambda " << lambda);
    CHECK(gss::test::max_error_over_max(analytic.v_render, numeric) < 1e-6);
  }
}

TEST_CASE("loss_ref SSIM of an image with itself is 1 and its loss is 0", "[reference]") {
  const int w = 13, h = 9;
  const std::vector<double> x = random_image64(w, h, 3);
  CHECK(gss::ref::ssim(x, x, w, h) == Approx(1.0).epsilon(1e-12));
  const gss::ref::Loss l = gss::ref::image_loss(x, x, w, h);
  CHECK(std::abs(l.loss) < 1e-12);
  // x = y is a maximum of SSIM and the L1 subgradient is taken as 0 there: the gradient vanishes.
  double m = 0;
  for (double g : l.v_render) m = std::max(m, std::abs(g));
  CHECK(m < 1e-12);
}

TEST_CASE("loss_ref matches closed forms on constant images", "[reference]") {
  // With x = a and y = b everywhere, a pixel whose window keeps mass s inside the image has
  // mx = s a, E[x^2] = s a^2, so var x = (s - s^2) a^2, cov = (s - s^2) a b, var y = (s - s^2) b^2.
  const int w = 21, h = 17;
  const double a = 0.7, b = 0.3, c1 = 1e-4, c2 = 9e-4;
  const std::vector<double> x(size_t(w) * h * 3, a), y(size_t(w) * h * 3, b);
  const std::vector<double> map = gss::ref::ssim_map(x, y, w, h);
  double mean = 0;
  for (int i = 0; i < h; ++i)
    for (int j = 0; j < w; ++j) {
      const double s = mass_inside(i, h) * mass_inside(j, w);
      const double v = s - s * s;
      const double expect = (2 * s * s * a * b + c1) * (2 * v * a * b + c2) /
                            ((s * s * (a * a + b * b) + c1) * (v * (a * a + b * b) + c2));
      for (int c = 0; c < 3; ++c) REQUIRE(map[(size_t(i) * w + j) * 3 + c] == Approx(expect).epsilon(1e-12));
      mean += 3 * expect;
    }
  mean /= double(map.size());
  // The interior reduces to the textbook (2ab + C1) / (a^2 + b^2 + C1).
  CHECK(map[(size_t(8) * w + 10) * 3] == Approx((2 * a * b + c1) / (a * a + b * b + c1)).epsilon(1e-12));
  const gss::ref::Loss l = gss::ref::image_loss(x, y, w, h, 0.2, false);
  CHECK(l.l1 == Approx(a - b).epsilon(1e-12));
  CHECK(l.ssim == Approx(mean).epsilon(1e-12));
  CHECK(l.loss == Approx(0.8 * (a - b) + 0.2 * (1 - mean)).epsilon(1e-12));
}

TEST_CASE("loss_ref L1-only gradient is sign / count", "[reference]") {
  const int w = 5, h = 4;
  const std::vector<double> x = random_image64(w, h, 4), y = random_image64(w, h, 5);
  const gss::ref::Loss l = gss::ref::image_loss(x, y, w, h, 0.0, true);
  const double n = double(x.size());
  for (size_t k = 0; k < x.size(); ++k) CHECK(l.v_render[k] == (x[k] > y[k] ? 1.0 : -1.0) / n);
}

// The device against the reference.
using namespace gss;

namespace {

using test::random_image;

// A render that resembles the target (SSIM well above 0, as in training) plus some noise.
std::vector<float> near_image(const std::vector<float>& target, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> n(0.f, 0.1f);
  std::vector<float> v(target.size());
  for (size_t k = 0; k < v.size(); ++k) v[k] = target[k] + n(rng);
  return v;
}

void check_against_reference(Context& ctx, const std::vector<float>& x, const std::vector<float>& y, int w, int h,
                             float lambda) {
  const Buffer bx = make_buffer(ctx, "test", x), by = make_buffer(ctx, "test", y);
  const LossResult dev = image_loss(ctx, bx, by, w, h, lambda, true);
  const ref::Loss r = ref::image_loss(test::to_double(x), test::to_double(y), w, h, lambda, true);
  CHECK(std::abs(dev.loss - r.loss) <= 1e-5 * std::abs(r.loss));
  CHECK(std::abs(dev.l1 - r.l1) <= 1e-5 * std::abs(r.l1));
  CHECK(std::abs(dev.ssim - r.ssim) <= 1e-5 * std::abs(r.ssim));
  const std::vector<float> g = dev.v_render.download<float>(x.size());
  CHECK(test::rel_error(test::to_double(g), r.v_render) <= 1e-4);
  CHECK(std::abs(ssim(ctx, x, y, w, h) - r.ssim) <= 1e-5 * std::abs(r.ssim));
}

}  // namespace

TEST_CASE("image_loss matches the float64 reference", "[kernel]") {
  Context& ctx = test::context();
  for (const auto& [w, h] : {std::pair{37, 29}, std::pair{64, 48}}) {
    const std::vector<float> y = random_image(w, h, 11);
    DYNAMIC_SECTION(w << "x" << h << " unrelated images") {
      check_against_reference(ctx, random_image(w, h, 12), y, w, h, 0.2f);
    }
    DYNAMIC_SECTION(w << "x" << h << " similar images") {
      check_against_reference(ctx, near_image(y, 13), y, w, h, 0.2f);
    }
    DYNAMIC_SECTION(w << "x" << h << " SSIM only") {
      check_against_reference(ctx, near_image(y, 14), y, w, h, 1.0f);
    }
  }
}

TEST_CASE("evaluation SSIM under a device budget is taken over bands and equals the whole image's", "[kernel]") {
  Context& ctx = test::context();
  const int w = 64, h = 48;
  const std::vector<float> y = random_image(w, h, 21), x = near_image(y, 22);
  Ledger& ledger = ctx.ledger();
  ledger.reset_peaks();
  const double whole = ssim(ctx, x, y, w, h);
  const uint64_t held = ledger.current(Residency::device);
  const uint64_t need = ledger.peak(Residency::device) - held;
  struct NoBudget {
    Ledger& l;
    ~NoBudget() { l.set_device_budget(0); }
  } restore{ledger};
  ledger.set_device_budget(held + need / 2);
  {  // the whole image's planes no longer fit
    const Buffer bx = make_buffer(ctx, "test", x), by = make_buffer(ctx, "test", y);
    CHECK_THROWS_AS(image_loss(ctx, bx, by, w, h, 0.2f, false), OutOfDeviceMemory);
  }
  ledger.reset_peaks();
  const double banded = ssim(ctx, x, y, w, h);
  CHECK(ledger.peak(Residency::device) <= held + need / 2);
  CHECK(std::abs(banded - whole) <= 1e-12 * std::abs(whole));
  const ref::Loss r = ref::image_loss(test::to_double(x), test::to_double(y), w, h, 0.2f, false);
  CHECK(std::abs(banded - r.ssim) <= 1e-5 * std::abs(r.ssim));
  ledger.set_device_budget(held + 1024);  // not even one-row bands fit: the budget error
  CHECK_THROWS_AS(ssim(ctx, x, y, w, h), OutOfDeviceMemory);
}

TEST_CASE("image_loss stays finite on flat and saturated images", "[kernel]") {
  Context& ctx = test::context();
  const int w = 37, h = 29;
  const size_t n = size_t(w) * h * 3;
  const std::vector<float> zeros(n, 0.f), ones(n, 1.f), grey(n, 0.5f);
  std::vector<float> clipped = random_image(w, h, 21);
  for (float& v : clipped) v = v < 0.5f ? 0.f : 1.f;  // every pixel saturated at 0 or 1
  const std::vector<std::pair<const std::vector<float>*, const std::vector<float>*>> cases = {
      {&zeros, &zeros}, {&ones, &ones},     {&zeros, &ones},      {&grey, &grey},
      {&grey, &ones},   {&clipped, &zeros}, {&clipped, &clipped}, {&clipped, &ones}};
  for (size_t c = 0; c < cases.size(); ++c) {
    INFO("case " << c);
    const std::vector<float>& x = *cases[c].first;
    const std::vector<float>& y = *cases[c].second;
    const Buffer bx = make_buffer(ctx, "test", x), by = make_buffer(ctx, "test", y);
    const LossResult dev = image_loss(ctx, bx, by, w, h);
    const std::vector<float> g = dev.v_render.download<float>(n);
    REQUIRE(std::isfinite(dev.loss));
    REQUIRE(test::all_finite(g));
    const ref::Loss r = ref::image_loss(test::to_double(x), test::to_double(y), w, h, 0.2, true);
    CHECK(dev.loss == Approx(r.loss).epsilon(1e-5).margin(1e-7));
    CHECK(dev.ssim == Approx(r.ssim).epsilon(1e-5));
    // Identical images give a zero gradient, so compare absolutely against the reference's scale.
    double err = 0, scale = 1.0 / double(n);
    for (size_t k = 0; k < n; ++k) err = std::max(err, std::abs(double(g[k]) - r.v_render[k]));
    CHECK(err <= 1e-4 * scale);
  }
}

TEST_CASE("image_loss is bit-identical across runs", "[kernel]") {
  Context& ctx = test::context();
  const int w = 64, h = 48;
  const std::vector<float> y = random_image(w, h, 31), x = near_image(y, 32);
  const Buffer bx = make_buffer(ctx, "test", x), by = make_buffer(ctx, "test", y);
  const LossResult a = image_loss(ctx, bx, by, w, h), b = image_loss(ctx, bx, by, w, h);
  CHECK(std::memcmp(&a.loss, &b.loss, sizeof(double)) == 0);
  CHECK(std::memcmp(&a.ssim, &b.ssim, sizeof(double)) == 0);
  CHECK(std::memcmp(&a.l1, &b.l1, sizeof(double)) == 0);
  const std::vector<float> ga = a.v_render.download<float>(x.size()), gb = b.v_render.download<float>(x.size());
  CHECK(std::memcmp(ga.data(), gb.data(), ga.size() * sizeof(float)) == 0);
  // Without the gradient the values are the same bits and no gradient buffer is made.
  const LossResult c = image_loss(ctx, bx, by, w, h, 0.2f, false);
  CHECK(std::memcmp(&a.loss, &c.loss, sizeof(double)) == 0);
  CHECK(c.v_render.bytes() == 0);
}

// Timing only (hidden): loss forward + backward at the benchmark resolution.
TEST_CASE("image_loss timing at 648x420", "[.][bench]") {
  Context& ctx = test::context();
  const int w = 648, h = 420;
  const std::vector<float> y = random_image(w, h, 41), x = near_image(y, 42);
  const Buffer bx = make_buffer(ctx, "test", x), by = make_buffer(ctx, "test", y);
  image_loss(ctx, bx, by, w, h);  // warm-up: program build
  for (const bool grad : {true, false}) {
    const int reps = 20;
    double best = 1e30, total = 0;
    for (int r = 0; r < reps; ++r) {
      const auto t0 = std::chrono::steady_clock::now();
      const LossResult l = image_loss(ctx, bx, by, w, h, 0.2f, grad);
      ctx.finish();
      const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      best = std::min(best, ms);
      total += ms;
    }
    WARN("loss " << (grad ? "fwd+bwd" : "fwd only") << " 648x420: best " << best << " ms, mean " << total / reps
                 << " ms");
  }
}
