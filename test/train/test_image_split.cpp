// Balance-aware image splitting: a view rendered in parts has the whole view's render, loss and gradients
// (up to the order of float additions), the parts are balanced and smaller than the view, and a device
// budget too small for the whole view makes the parts split until they fit.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>

#include "render/gather.h"
#include "runtime/ledger.h"
#include "support/device.h"
#include "support/scenes.h"
#include "train/image_split.h"

using namespace gss;

namespace {

struct SplitScene {
  Camera cam;
  GaussianSet gaussians;
  DeviceScene device;
  VisibleSet visible;
  std::vector<float> opacity, sh;  // rows of the visible set
  Image target;
};

SplitScene make_split_scene(int width, int height, size_t n, uint32_t seed) {
  SplitScene s;
  s.cam = test::make_camera(width, height);
  s.gaussians = test::random_scene(n, 2, seed, s.cam, -3.5f, -2.f);
  s.device = upload_scene(test::context(), s.gaussians);
  s.visible = cull_visible(test::context(), s.device.geometry(), s.cam);
  const size_t K3 = 3 * size_t(s.device.K());
  for (uint32_t g : s.visible.host) {
    s.opacity.push_back(s.gaussians.opacity_logits[g]);
    s.sh.insert(s.sh.end(), s.gaussians.sh_coeffs.begin() + g * K3, s.gaussians.sh_coeffs.begin() + (g + 1) * K3);
  }
  s.target.width = width;
  s.target.height = height;
  s.target.channels = 3;
  const std::vector<float> noise = test::random_normal(size_t(width) * height * 3, seed + 1);
  for (float v : noise) s.target.pixels.push_back(std::clamp(0.5f + 0.2f * v, 0.f, 1.f));
  return s;
}

ViewGrads grads_in(const SplitScene& s, std::vector<PixelRect> regions) {
  const ViewInputs in{&s.device, &s.visible, &s.opacity, &s.sh, s.device.sh_degree};
  RenderSettings settings;
  settings.background = {0.1f, 0.2f, 0.3f};
  return view_gradients(test::context(), in, s.cam, settings, s.target, 0.2f, std::move(regions));
}

std::vector<double> host(const Buffer& b, size_t n) { return test::to_double(b.download<float>(n)); }

// Every output of a split run against the whole-view run.
void check_same(const ViewGrads& parts, const ViewGrads& whole, uint32_t m) {
  CHECK(parts.loss.loss == Approx(whole.loss.loss).epsilon(1e-6));
  CHECK(parts.loss.l1 == Approx(whole.loss.l1).epsilon(1e-6));
  CHECK(parts.loss.ssim == Approx(whole.loss.ssim).epsilon(1e-6));
  double max_pixel = 0;
  for (size_t i = 0; i < whole.render.size(); ++i)
    max_pixel = std::max(max_pixel, double(std::abs(parts.render[i] - whole.render[i])));
  INFO("max pixel difference " << max_pixel);
  CHECK(max_pixel < 1e-5);
  struct Pair {
    const char* name;
    std::vector<double> a, b;
  };
  const std::vector<Pair> pairs = {
      {"means", host(parts.v_means, 3 * m), host(whole.v_means, 3 * m)},
      {"quats", host(parts.v_quats, 4 * m), host(whole.v_quats, 4 * m)},
      {"log_scales", host(parts.v_log_scales, 3 * m), host(whole.v_log_scales, 3 * m)},
      {"means2d", host(parts.v_means2d, 2 * m), host(whole.v_means2d, 2 * m)},
      {"opacity", test::to_double(parts.v_opacity), test::to_double(whole.v_opacity)},
      {"sh", test::to_double(parts.v_sh), test::to_double(whole.v_sh)}};
  for (const Pair& p : pairs) {
    const double err = test::rel_error(p.a, p.b);
    INFO(p.name << ": ||split - whole|| / ||whole|| = " << err);
    CHECK(err < 1e-5);
  }
}

}  // namespace

TEST_CASE("a view rendered in balanced parts has the whole view's render, loss and gradients", "[train][split]") {
  // 200 x 120 is 13 x 8 tiles: parts end mid-tile at the right and bottom borders.
  const SplitScene s = make_split_scene(200, 120, 3000, 11);
  const uint32_t m = s.visible.count;
  REQUIRE(m > 1000);
  const ViewGrads whole = grads_in(s, {PixelRect{}});
  REQUIRE(whole.regions.size() == 1);

  PixelRect left, right;
  REQUIRE(split_balanced(test::context(), s.device.geometry(), s.cam, {}, whole_view(s.cam), left, right));
  CHECK(left.x0 == 0);
  CHECK(left.x1 == right.x0);
  CHECK(right.x1 == 200);
  CHECK(left.x1 % 16 == 0);
  const uint32_t n_left = count_visible(test::context(), s.device.geometry(), s.cam, {}, with_halo(left, s.cam));
  const uint32_t n_right = count_visible(test::context(), s.device.geometry(), s.cam, {}, with_halo(right, s.cam));
  INFO("visible: whole " << m << ", left " << n_left << ", right " << n_right);
  CHECK(n_left < m);
  CHECK(n_right < m);
  CHECK(std::max(n_left, n_right) < 0.7 * m);  // balanced: each part about half (plus its halo)

  SECTION("two parts") { check_same(grads_in(s, {left, right}), whole, m); }
  SECTION("four parts, split across both axes") {
    PixelRect a, b, c, d;
    REQUIRE(split_balanced(test::context(), s.device.geometry(), s.cam, {}, left, a, b));
    REQUIRE(split_balanced(test::context(), s.device.geometry(), s.cam, {}, right, c, d));
    CHECK(a.y1 == b.y0);  // 96 x 120 halves are taller than wide: cut across rows
    check_same(grads_in(s, {a, b, c, d}), whole, m);
  }
}

TEST_CASE("a device budget too small for the whole view splits it until the parts fit", "[train][split]") {
  const SplitScene s = make_split_scene(256, 160, 6000, 12);
  const uint32_t m = s.visible.count;
  Ledger& ledger = test::context().ledger();
  const uint64_t held = ledger.current(Residency::device);
  ledger.reset_peaks();
  const ViewGrads whole = grads_in(s, {PixelRect{}});
  const uint64_t whole_peak = ledger.peak(Residency::device) - held;
  struct Unbudget {
    Ledger& l;
    ~Unbudget() { l.set_device_budget(0); }
  } unbudget{ledger};
  // What is held now plus 60% of the whole view's working set: the whole view is refused, halves fit.
  const uint64_t held_with_whole = ledger.current(Residency::device);
  ledger.set_device_budget(held_with_whole + uint64_t(0.6 * double(whole_peak)));
  const ViewGrads split = grads_in(s, {PixelRect{}});
  INFO("whole view peak " << whole_peak << " B; parts: " << split.regions.size());
  CHECK(split.regions.size() >= 2);
  check_same(split, whole, m);

  // Nothing fits: a budget below what one tile needs fails with the ledger's message.
  ledger.set_device_budget(ledger.current(Residency::device) + 4096);
  CHECK_THROWS_AS(grads_in(s, {PixelRect{}}), OutOfDeviceMemory);
}
