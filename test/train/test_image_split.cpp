// Balance-aware image splitting: a view rendered in parts has the whole view's render, loss and gradients
// (up to the order of float additions), the parts are balanced and smaller than the view, and a device
// budget too small for the whole view makes the parts split until they fit. The cut is chosen from one
// projection pass whose counts equal the halves' culls at every tile line.
#include <catch2/catch.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <utility>

#include "reference/project_ref.h"
#include "reference/split_ref.h"
#include "render/bin.h"
#include "render/gather.h"
#include "gsscale/ledger.h"
#include "support/device.h"
#include "support/scenes.h"
#include "train/image_split.h"

using namespace gss;

namespace {

struct SplitScene {
  Camera cam;
  GaussianSet gaussians;
  SceneBuffers device;
  VisibleSet visible;
  std::vector<float> opacity, sh;  // rows of the visible set
  Image target;
};

SplitScene make_split_scene(int width, int height, size_t n, uint32_t seed) {
  SplitScene s;
  s.cam = test::make_camera(width, height);
  s.gaussians = test::random_scene(n, 2, seed, s.cam, -3.5f, -2.f);
  s.device = upload_scene_buffers(test::context(), s.gaussians);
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

  // Evaluation under the same budget renders in parts too: the same pixels.
  RenderSettings settings;
  settings.background = {0.1f, 0.2f, 0.3f};
  const ViewInputs in{&s.device, &s.visible, &s.opacity, &s.sh, s.device.sh_degree};
  CHECK(render_view(test::context(), in, s.cam, settings) == whole.render);
  // A quarter of the whole step's working set: the render stays within it (in parts when refused whole).
  ledger.reset_peaks();
  ledger.set_device_budget(held_with_whole + uint64_t(0.25 * double(whole_peak)));
  CHECK(render_view(test::context(), in, s.cam, settings) == whole.render);
  CHECK(ledger.peak(Residency::device) <= held_with_whole + uint64_t(0.25 * double(whole_peak)));

  // Nothing fits: a budget below what one tile needs fails with the ledger's message.
  ledger.set_device_budget(ledger.current(Residency::device) + 4096);
  CHECK_THROWS_AS(grads_in(s, {PixelRect{}}), OutOfDeviceMemory);
}

namespace {

// split_balanced before it counted every cut in one pass: a binary search over tile lines, two device culls
// (count_visible of both halves' halo windows) per probe. The reference for the cut it chooses.
bool split_by_search(const GaussianBuffers& geometry, const Camera& cam, const PixelRect& region, PixelRect& first,
                     PixelRect& second) {
  Context& ctx = test::context();
  const bool columns = region.width() >= region.height();
  const int lo_px = columns ? region.x0 : region.y0, hi_px = columns ? region.x1 : region.y1;
  const int lines = (hi_px - lo_px + kTileSize - 1) / kTileSize;
  if (lines < 2) return false;
  auto halves = [&](int cut_tiles, PixelRect& a, PixelRect& b) {
    const int cut = lo_px + cut_tiles * kTileSize;
    a = region;
    b = region;
    (columns ? a.x1 : a.y1) = cut;
    (columns ? b.x0 : b.y0) = cut;
  };
  auto imbalance = [&](int cut_tiles) {
    PixelRect a, b;
    halves(cut_tiles, a, b);
    const int64_t na = count_visible(ctx, geometry, cam, {}, with_halo(a, cam));
    const int64_t nb = count_visible(ctx, geometry, cam, {}, with_halo(b, cam));
    return na - nb;
  };
  int lo = 1, hi = lines - 1;
  while (lo < hi) {
    const int mid = (lo + hi) / 2;
    if (imbalance(mid) >= 0)
      hi = mid;
    else
      lo = mid + 1;
  }
  int best = lo;
  if (lo > 1 && std::llabs(imbalance(lo - 1)) < std::llabs(imbalance(lo))) best = lo - 1;
  halves(best, first, second);
  return true;
}

struct CutCounts {
  std::vector<int64_t> first, second;  // [lines]: each half's visible count at cut k = 1..lines-1
};

// The split_counts kernel's histograms for `region`, summed into counts per cut as split_balanced sums them.
CutCounts device_cut_counts(const GaussianBuffers& geometry, const Camera& cam, const PixelRect& region) {
  Context& ctx = test::context();
  const bool columns = region.width() >= region.height();
  const int lo_px = columns ? region.x0 : region.y0, hi_px = columns ? region.x1 : region.y1;
  const int lines = (hi_px - lo_px + kTileSize - 1) / kTileSize;
  const ProjectParams params;
  Buffer first_buffer = make_buffer(ctx, "test", std::vector<uint32_t>(size_t(lines), 0));
  Buffer last_buffer = make_buffer(ctx, "test", std::vector<uint32_t>(size_t(lines), 0));
  cl_kernel k = ctx.impl().kernel("image_split.cl", "split_counts");
  set_kernel_args(k, geometry.means->mem(), geometry.quats->mem(), geometry.log_scales->mem(), cl_uint(geometry.n),
                  viewmat_arg(cam), intrinsics_arg(cam), cl_int(cam.width), cl_int(cam.height), params.eps2d,
                  params.near_plane, params.far_plane, rect_arg(with_halo(region, cam)), cl_int(columns ? 0 : 1),
                  cl_int(lo_px), cl_int(kTileSize), cl_int(lines), first_buffer.mem(), last_buffer.mem());
  const size_t global = geometry.n;
  enqueue_kernel(ctx.compute_queue(), k, "split_counts", 1, &global, nullptr);
  const std::vector<uint32_t> first_cut = first_buffer.download<uint32_t>(size_t(lines));
  const std::vector<uint32_t> last_cut = last_buffer.download<uint32_t>(size_t(lines));
  CutCounts c{std::vector<int64_t>(size_t(lines), 0), std::vector<int64_t>(size_t(lines), 0)};
  int64_t sum = 0;
  for (int i = 1; i < lines; ++i) c.first[size_t(i)] = (sum += first_cut[size_t(i)]);
  sum = 0;
  for (int i = lines - 1; i >= 1; --i) c.second[size_t(i)] = (sum += last_cut[size_t(i)]);
  CHECK(first_cut[0] == 0);  // no cut 0
  CHECK(last_cut[0] == 0);
  return c;
}

}  // namespace

TEST_CASE("split_balanced counts every cut in one pass as count_visible does and cuts where the search did",
          "[train][split]") {
  // 200 x 120 is 13 x 8 tiles. Small Gaussians, and large ones whose boxes span many tiles (and the view).
  const auto log_scales = GENERATE(std::make_pair(-3.5f, -2.f), std::make_pair(-2.f, -0.5f));
  const Camera cam = test::make_camera(200, 120);
  const GaussianSet gs = test::random_scene(4000, 0, 21, cam, log_scales.first, log_scales.second);
  const SceneBuffers device = upload_scene_buffers(test::context(), gs);
  const GaussianBuffers geometry = device.geometry();
  // count_visible is what the counts must equal; the float64 reference (split_ref, from the reference
  // projection) checks both against the definition, up to Gaussians on a window edge within float error.
  const ref::Projection projection = ref::project_fwd(test::to_double(gs.means), test::to_double(gs.quats),
                                                      test::to_double(gs.log_scales), test::to_ref(cam));
  const std::vector<PixelRect> regions = {
      whole_view(cam),     // columns, the last tile 8 pixels wide
      {0, 0, 96, 120},     // a left half: rows, the last tile 8 pixels tall
      {96, 0, 144, 120},   // a tall part in the middle: halos on every side but the top and bottom
      {48, 16, 64, 112},   // one tile wide: rows
      {0, 96, 200, 120},   // the bottom strip: columns
      {64, 32, 112, 64}};  // an inner part with halos on all four sides
  for (const PixelRect& region : regions) {
    INFO("region [" << region.x0 << ", " << region.x1 << ") x [" << region.y0 << ", " << region.y1 << ")");
    const CutCounts counts = device_cut_counts(geometry, cam, region);
    const ref::SplitCounts reference =
        ref::split_counts(projection, cam.width, cam.height, {region.x0, region.y0, region.x1, region.y1}, kTileSize);
    REQUIRE(counts.first.size() == reference.first.size());
    const bool columns = region.width() >= region.height();
    CHECK(reference.columns == columns);
    for (size_t k = 1; k < counts.first.size(); ++k) {
      PixelRect a = region, b = region;
      const int cut = (columns ? region.x0 : region.y0) + int(k) * kTileSize;
      (columns ? a.x1 : a.y1) = cut;
      (columns ? b.x0 : b.y0) = cut;
      const int64_t culled_a = count_visible(test::context(), geometry, cam, {}, with_halo(a, cam));
      const int64_t culled_b = count_visible(test::context(), geometry, cam, {}, with_halo(b, cam));
      INFO("cut " << k << ": first " << counts.first[k] << " (culled " << culled_a << ", reference "
                  << reference.first[k] << "), second " << counts.second[k] << " (culled " << culled_b
                  << ", reference " << reference.second[k] << ")");
      CHECK(counts.first[k] == culled_a);
      CHECK(counts.second[k] == culled_b);
      // A Gaussian whose box edge is within float error of a window edge, or whose radius ceil() rounds the
      // other way (test_project: a few in thousands), may differ from the float64 reference.
      CHECK(std::abs(counts.first[k] - reference.first[k]) <= 3);
      CHECK(std::abs(counts.second[k] - reference.second[k]) <= 3);
      CHECK(culled_a > 0);
      CHECK(culled_b > 0);
    }
    PixelRect first, second, search_first, search_second;
    REQUIRE(split_balanced(test::context(), geometry, cam, {}, region, first, second));
    REQUIRE(split_by_search(geometry, cam, region, search_first, search_second));
    CHECK(first == search_first);
    CHECK(second == search_second);
  }

  // One tile across the longer side: nothing to cut.
  for (const PixelRect& tile : {PixelRect{32, 32, 48, 48}, PixelRect{192, 112, 200, 120}}) {
    PixelRect first, second;
    CHECK_FALSE(split_balanced(test::context(), geometry, cam, {}, tile, first, second));
  }
}

// Hidden: ./test_train "[.bench]". split_balanced on 1M Gaussians, one projection pass against the binary
// search's two culls per probe (split_by_search), in the same run.
TEST_CASE("split_balanced timing at 1M Gaussians", "[.bench]") {
  using Clock = std::chrono::steady_clock;
  const Camera cam = test::make_camera(1280, 720);
  const SceneBuffers device = upload_scene_buffers(test::context(), test::random_scene(1000000, 0, 5, cam, -5.f, -3.f));
  const GaussianBuffers geometry = device.geometry();
  const PixelRect view = whole_view(cam);
  PixelRect a, b, search_a, search_b;
  split_balanced(test::context(), geometry, cam, {}, view, a, b);  // kernel builds
  split_by_search(geometry, cam, view, search_a, search_b);
  CHECK(a == search_a);
  double one_pass = 1e30, search = 1e30;
  for (int rep = 0; rep < 2; ++rep) {
    auto t0 = Clock::now();
    split_balanced(test::context(), geometry, cam, {}, view, a, b);
    auto t1 = Clock::now();
    split_by_search(geometry, cam, view, search_a, search_b);
    auto t2 = Clock::now();
    one_pass = std::min(one_pass, std::chrono::duration<double, std::milli>(t1 - t0).count());
    search = std::min(search, std::chrono::duration<double, std::milli>(t2 - t1).count());
  }
  WARN("split_balanced, 1280x720 view, 1M Gaussians (best of 2): one pass "
       << one_pass << " ms, binary search " << search << " ms, ratio " << search / one_pass);
  CHECK(a == search_a);
}
