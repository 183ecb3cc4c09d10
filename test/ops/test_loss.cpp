// Loss kernels (cl/loss.cl) against the float64 reference: values, gradient, degenerate images, and
// bit-identical reruns.
#include <catch2/catch.hpp>
#include <chrono>
#include <cmath>
#include <cstring>
#include <random>
#include <vector>

#include "reference/loss_ref.h"
#include "support/device.h"
#include "support/scenes.h"
#include "train/loss.h"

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
