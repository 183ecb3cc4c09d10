// The indexed cull (render/cull_index.h) returns exactly cull_visible's set: the same ascending ids and the
// same slot map, on many views of a random cloud with a spread of scales (cameras outside and inside the
// cloud, Gaussians at the near plane, image-splitting windows), after in-place moves (refit), after the
// model changes size (rebuild) and from a fresh index on the same model (a resume). A float64 reference
// of the cell test checks the conservativeness argument itself: every cell holding a visible Gaussian
// passes it, and the device's float test keeps every cell the reference keeps.
#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstring>
#include <random>

#include "gsscale/ledger.h"
#include "optim/adam.h"
#include "render/cull_index.h"
#include "render/gather.h"
#include "render/project.h"
#include "render/renderer.h"
#include "support/device.h"
#include "support/scoped_env.h"

using namespace gss;

namespace {

using Rng = std::mt19937;
double uniform(Rng& rng, double a, double b) {
  return a + (b - a) * (rng() / 4294967296.0);
}
double normal(Rng& rng) {
  const double u1 = std::max(uniform(rng, 0, 1), 1e-12), u2 = uniform(rng, 0, 1);
  return std::sqrt(-2 * std::log(u1)) * std::cos(2 * M_PI * u2);
}

// n Gaussians in the cube [-10, 10]^3 (some in a dense clump), log-scales from tiny to large, some
// strongly anisotropic, random quaternions.
GaussianSet random_cloud(size_t n, uint32_t seed) {
  Rng rng(seed);
  GaussianSet g;
  g.sh_degree = 0;
  g.resize(n);
  for (size_t i = 0; i < n; ++i) {
    const bool clump = i % 5 == 0;
    for (int a = 0; a < 3; ++a) g.means[3 * i + a] = float(clump ? 2.0 + 0.5 * normal(rng) : uniform(rng, -10, 10));
    const double base = uniform(rng, -7, 0.7);
    for (int a = 0; a < 3; ++a)
      g.log_scales[3 * i + a] = float(i % 7 == 0 ? base + uniform(rng, -3, 0) : base + 0.3 * normal(rng));
    for (int a = 0; a < 4; ++a) g.quats[4 * i + a] = float(normal(rng));
  }
  return g;
}

Camera look_at(const double eye[3], const double target[3], double roll, double focal, int width, int height) {
  double f[3] = {target[0] - eye[0], target[1] - eye[1], target[2] - eye[2]};
  const double fl = std::sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2]);
  for (double& v : f) v /= fl;
  double up[3] = {std::sin(roll), std::cos(roll), 0.3};
  // right = f x up, down = f x right
  double r[3] = {f[1] * up[2] - f[2] * up[1], f[2] * up[0] - f[0] * up[2], f[0] * up[1] - f[1] * up[0]};
  const double rl = std::sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]);
  for (double& v : r) v /= rl;
  const double d[3] = {f[1] * r[2] - f[2] * r[1], f[2] * r[0] - f[0] * r[2], f[0] * r[1] - f[1] * r[0]};
  Camera cam;
  const double* rows[3] = {r, d, f};
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) cam.viewmat[4 * i + j] = float(rows[i][j]);
    cam.viewmat[4 * i + 3] = float(-(rows[i][0] * eye[0] + rows[i][1] * eye[1] + rows[i][2] * eye[2]));
  }
  cam.viewmat[15] = 1;
  cam.fx = cam.fy = float(focal);
  cam.cx = float(width * 0.5 + 3.7);
  cam.cy = float(height * 0.5 - 2.1);
  cam.width = width;
  cam.height = height;
  return cam;
}

struct View {
  Camera cam;
  ProjectParams params;
  PixelRect window;  // empty: the whole view
};

// Random views: outside the cube looking in, inside the cloud (in the clump too), looking away, with a
// Gaussian just beyond the near plane on the axis, and tile-aligned windows as image splitting makes them.
std::vector<View> random_views(const GaussianSet& g, int count, uint32_t seed) {
  Rng rng(seed);
  std::vector<View> views;
  for (int v = 0; v < count; ++v) {
    View view;
    const int width = 64 + 16 * int(rng() % 20) + (v % 3 == 0 ? 7 : 0), height = 48 + 16 * int(rng() % 14);
    double eye[3], target[3];
    const int kind = v % 5;
    for (int a = 0; a < 3; ++a) {
      eye[a] = kind == 0 ? uniform(rng, -30, 30) : kind == 1 ? 2.0 + normal(rng) : uniform(rng, -9, 9);
      target[a] = kind == 0 ? uniform(rng, -5, 5) : uniform(rng, -20, 20);
    }
    if (kind == 0 && std::fabs(eye[0]) < 12) eye[0] += 25;  // outside the cube
    if (kind == 4) {  // a Gaussian on the axis, just beyond (or before) the near plane
      const size_t i = rng() % g.size();
      for (int a = 0; a < 3; ++a) target[a] = g.means[3 * i + a];
      const double dist =
          std::sqrt((target[0] - eye[0]) * (target[0] - eye[0]) + (target[1] - eye[1]) * (target[1] - eye[1]) +
                    (target[2] - eye[2]) * (target[2] - eye[2]));
      const double want = uniform(rng, 0.005, 0.03);
      for (int a = 0; a < 3; ++a) eye[a] = target[a] + (eye[a] - target[a]) * want / dist;
    }
    view.cam = look_at(eye, target, uniform(rng, -3, 3), uniform(rng, 0.4, 2.0) * width, width, height);
    view.params.near_plane = kind == 3 ? float(uniform(rng, 0.5, 4)) : 0.01f;
    view.params.eps2d = v % 4 == 1 ? 0.f : 0.3f;
    if (v % 9 == 8) view.params.far_plane = float(uniform(rng, 5, 20));
    if (v % 2 == 1) {  // a window: tile-aligned start, any end inside the view
      const int tx = (width - 1) / 16, ty = (height - 1) / 16;
      const int x0 = 16 * int(rng() % (tx + 1)), y0 = 16 * int(rng() % (ty + 1));
      const int x1 = std::min(width, x0 + 1 + int(rng() % width)), y1 = std::min(height, y0 + 1 + int(rng() % height));
      view.window = {x0, y0, x1, y1};
    }
    views.push_back(view);
  }
  return views;
}

// The projections the indexed cull keeps for its set (VisibleSet::projected) are project_fwd's of the
// gathered rows, bit for bit.
void check_projected(const SceneBuffers& scene, const VisibleSet& set, const View& view) {
  Context& ctx = test::context();
  REQUIRE(set.projected.bytes() == size_t(set.count) * 8 * sizeof(float));
  if (set.count == 0) return;
  const Buffer means = gather_rows(ctx, scene.means, set, 3, "test"),
               quats = gather_rows(ctx, scene.quats, set, 4, "test");
  const Buffer log_scales = gather_rows(ctx, scene.log_scales, set, 3, "test");
  const Buffer logits = gather_rows(ctx, scene.opacity_logits, set, 1, "test");
  const Projection want = project_fwd(ctx, {set.count, &means, &quats, &log_scales, &logits}, view.cam, view.params);
  const Projection got = project_unpack(ctx, set.projected, logits, set.count);
  const size_t m = set.count;
  CHECK(got.means2d.download<uint32_t>(2 * m) == want.means2d.download<uint32_t>(2 * m));
  CHECK(got.depths.download<uint32_t>(m) == want.depths.download<uint32_t>(m));
  CHECK(got.conics.download<uint32_t>(3 * m) == want.conics.download<uint32_t>(3 * m));
  CHECK(got.radii.download<int32_t>(2 * m) == want.radii.download<int32_t>(2 * m));
  CHECK(got.opacities.download<uint32_t>(m) == want.opacities.download<uint32_t>(m));
}

// Every view: the index's set equals the brute force's (ids and slots, and its projections are
// project_fwd's), with the slot map fresh or recycled from the view before; returns the visible and
// candidate totals.
std::pair<uint64_t, uint64_t> check_views(CullIndex& index, const SceneBuffers& scene, const std::vector<View>& views) {
  Context& ctx = test::context();
  const GaussianBuffers geometry = scene.geometry();
  uint64_t visible = 0, candidates = 0;
  const uint64_t recycled_before = index.stats().recycled_slot_maps;
  for (size_t v = 0; v < views.size(); ++v) {
    const View& view = views[v];
    const VisibleSet brute = cull_visible(ctx, geometry, view.cam, view.params, view.window);
    VisibleSet indexed = index.cull(ctx, geometry, view.cam, view.params, view.window);
    INFO("view " << v << ": " << brute.count << " visible");
    REQUIRE(indexed.count == brute.count);
    CHECK(indexed.host == brute.host);
    CHECK(indexed.ids.download<uint32_t>(indexed.count) == brute.host);
    CHECK(indexed.slots.download<int32_t>(geometry.n) == brute.slots.download<int32_t>(geometry.n));
    check_projected(scene, indexed, view);
    visible += brute.count;
    candidates += uint64_t(index.stats().candidate_cells) * kCullCellSize;
    // Every other view hands its set back, so the next cull writes over this view's slot map (the
    // trainer's case) and the one after that gets a fresh map.
    if (v % 2 == 0) index.recycle(std::move(indexed));
  }
  if (views.size() > 2) CHECK(index.stats().recycled_slot_maps > recycled_before);
  return {visible, candidates};
}

// The cell test of the conservativeness argument in float64 and exact form (no slack, no margin): a cell
// whose box of means and largest scale can hold a Gaussian the view keeps.
bool cell_test_ref(const double lo[3], const double hi[3], double S, const Camera& cam, const ProjectParams& p,
                   const PixelRect& w) {
  double R[9], t[3];
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) R[3 * i + j] = cam.viewmat[4 * i + j];
    t[i] = cam.viewmat[4 * i + 3];
  }
  double sigma2 = 0;
  for (int i = 0; i < 3; ++i) {
    double row = 0;
    for (int j = 0; j < 3; ++j) {
      double d = 0;
      for (int k = 0; k < 3; ++k) d += R[3 * k + i] * R[3 * k + j];
      row += std::fabs(d);
    }
    sigma2 = std::max(sigma2, row);
  }
  const double fx = cam.fx, fy = cam.fy, cx = cam.cx, cy = cam.cy, W = cam.width, H = cam.height;
  const double Lx = std::max(std::fabs((W - cx) / fx + 0.15 * W / fx), std::fabs(cx / fx + 0.15 * W / fx));
  const double Ly = std::max(std::fabs((H - cy) / fy + 0.15 * H / fy), std::fabs(cy / fy + 0.15 * H / fy));
  const double kx = 3.33 * fx * std::sqrt(1 + Lx * Lx) * std::sqrt(sigma2) * S;
  const double ky = 3.33 * fy * std::sqrt(1 + Ly * Ly) * std::sqrt(sigma2) * S;
  const double B = 3.33 * std::sqrt(std::max(double(p.eps2d), 0.0)) + 1;
  // Largest value over the box of a . (R m + t) + k.
  auto box_max = [&](const double a[3], double k) {
    double v = k;
    for (int j = 0; j < 3; ++j) {
      double n = 0;
      for (int i = 0; i < 3; ++i) n += a[i] * R[3 * i + j];
      v += std::max(n * lo[j], n * hi[j]);
    }
    for (int i = 0; i < 3; ++i) v += a[i] * t[i];
    return v;
  };
  const double left[3] = {fx, 0, cx + B - w.x0}, right[3] = {-fx, 0, w.x1 - cx + B};
  const double top[3] = {0, fy, cy + B - w.y0}, bottom[3] = {0, -fy, w.y1 - cy + B};
  const double z[3] = {0, 0, 1}, minus_z[3] = {0, 0, -1};
  return box_max(left, kx) > 0 && box_max(right, kx) > 0 && box_max(top, ky) > 0 && box_max(bottom, ky) > 0 &&
         box_max(z, -p.near_plane) > 0 && box_max(minus_z, p.far_plane) > 0;
}

// After geometry_moved: the cells whose Gaussians (finite means) all stayed in their old bounds (box, and
// every log-scale under the limit) keep those bounds bit for bit, unless they pass every view (`always`);
// every other cell was refitted (its bounds changed), and every cell's bounds now hold its Gaussians.
void expect_refits(const CullIndex& index, const std::vector<float>& before, const std::vector<float>& means,
                   const std::vector<float>& log_scales) {
  const std::vector<float> after = index.cell_bounds();
  const std::vector<uint32_t> perm = index.permutation();
  size_t kept = 0, refitted = 0;
  for (size_t c = 0; c * 8 < before.size(); ++c) {
    const float* b = before.data() + 8 * c;
    if (b[7] > 0.5f) continue;  // always: never checked
    const float* a = after.data() + 8 * c;
    bool left = false, held = true;
    for (size_t s = c * kCullCellSize; s < std::min(perm.size(), (c + 1) * kCullCellSize); ++s) {
      const float* m = means.data() + 3 * size_t(perm[s]);
      const float* ls = log_scales.data() + 3 * size_t(perm[s]);
      if (!std::isfinite(m[0]) || !std::isfinite(m[1]) || !std::isfinite(m[2])) continue;
      for (int k = 0; k < 3; ++k) {
        left = left || m[k] < b[k] || m[k] > b[4 + k] || ls[k] > b[3];
        held = held && m[k] >= a[k] && m[k] <= a[4 + k] && !(ls[k] > a[3]);
      }
    }
    const bool same = std::memcmp(b, a, 8 * sizeof(float)) == 0;
    INFO("cell " << c << (left ? ": a Gaussian left its bounds" : ": its Gaussians stayed in bounds"));
    CHECK(same == !left);  // refitted exactly when one left
    CHECK(held);
    ++(left ? refitted : kept);
  }
  CHECK(kept > 0);  // the rates leave some cells alone and move some Gaussians out of others
  CHECK(refitted > 0);
}

}  // namespace

TEST_CASE("the indexed cull returns cull_visible's ids and slots on many views", "[kernel][cull]") {
  Context& ctx = test::context();
  GaussianSet g = random_cloud(40000, 7);
  SceneBuffers scene = upload_scene_buffers(ctx, g);
  CullIndex index(true);
  const std::vector<View> views = random_views(g, 60, 11);
  const auto [visible, candidates] = check_views(index, scene, views);
  CHECK(index.stats().builds == 1);
  CHECK(visible > 0);
  // The cells prune: far fewer Gaussians tested than the views' total.
  CHECK(candidates < uint64_t(views.size()) * g.size() * 6 / 10);
  CHECK(candidates < 4 * visible);
  // The index's own bytes (permutation, cell of each Gaussian, bounds and dirty flags of the cells and of
  // their groups) are in the ledger.
  CHECK(index.stats().groups == (index.stats().cells + kCullGroupCells - 1) / kCullGroupCells);
  CHECK(index.stats().device_bytes == g.size() * 8 + (index.stats().cells + index.stats().groups) * 36);
  uint64_t ledger_bytes = 0;
  for (const auto& h : ctx.ledger().holders(Residency::device))
    if (h.owner == "cull index") ledger_bytes += h.bytes;
  CHECK(ledger_bytes == index.stats().device_bytes);

  SECTION("one Gaussian per work-item (GSS_KERNEL_LANES=1, a GPU's build) culls the same sets and projections") {
    for (const View& view : random_views(g, 20, 16)) {
      const VisibleSet wide = index.cull(ctx, scene.geometry(), view.cam, view.params, view.window);
      test::ScopedEnv lanes("GSS_KERNEL_LANES", "1");
      const VisibleSet narrow = index.cull(ctx, scene.geometry(), view.cam, view.params, view.window);
      const VisibleSet brute = cull_visible(ctx, scene.geometry(), view.cam, view.params, view.window);
      REQUIRE(narrow.count == wide.count);
      CHECK(narrow.host == wide.host);
      CHECK(brute.host == wide.host);
      CHECK(narrow.projected.download<uint32_t>(8 * size_t(narrow.count)) ==
            wide.projected.download<uint32_t>(8 * size_t(wide.count)));
    }
  }
  SECTION("after in-place moves of the geometry (refit)") {
    Rng rng(3);
    for (size_t i = 0; i < g.size(); ++i) {
      for (int a = 0; a < 3; ++a) g.means[3 * i + a] += float(0.3 * normal(rng));
      for (int a = 0; a < 3; ++a) g.log_scales[3 * i + a] += float(0.5 * normal(rng));
    }
    scene.means.upload(g.means);
    scene.log_scales.upload(g.log_scales);
    index.geometry_moved(ctx, scene.geometry());
    check_views(index, scene, random_views(g, 30, 12));
    CHECK(index.stats().builds == 1);
    CHECK(index.stats().refits == 1);
  }
  SECTION("after Adam moves the geometry and marks the cells itself (adam_geometry_slots)") {
    // The same model twice: one index refitted after adam_step_slots by its own pass (cull_check), the
    // other after the fused step that checks the rows it moves. Two pairs of rates: the means leave their
    // cells' boxes (the log-scales stay under their limits), or the log-scales pass their limits (the means
    // stay in), so that each kind of comparison decides some cells and not all.
    for (const bool means_leave : {true, false}) {
      CAPTURE(means_leave);
      const GaussianSet& h = g;
      SceneBuffers plain = upload_scene_buffers(ctx, h), fused = upload_scene_buffers(ctx, h);
      CullIndex plain_index(true), fused_index(true);
      check_views(plain_index, plain, random_views(h, 4, 20));
      check_views(fused_index, fused, random_views(h, 4, 20));
      const size_t n = h.size();
      AdamState means_a = make_adam_state(ctx, 3 * n, "test"), scales_a = make_adam_state(ctx, 3 * n, "test");
      AdamState means_b = make_adam_state(ctx, 3 * n, "test"), scales_b = make_adam_state(ctx, 3 * n, "test");
      const AdamParams means_p{means_leave ? 0.3f : 0.01f}, scales_p{means_leave ? 0.02f : 0.3f};
      Rng rng(9);
      for (int t = 1; t <= 3; ++t) {
        std::vector<int> slot(n, -1);
        std::vector<float> v_means, v_scales;
        for (size_t i = 0; i < n; ++i) {
          if (rng() % 4 != 0) continue;  // a quarter seen
          slot[i] = int(v_means.size() / 3);
          for (int a = 0; a < 3; ++a) {
            v_means.push_back(float(normal(rng)));
            v_scales.push_back(float(normal(rng)));
          }
        }
        const Buffer slots = make_buffer(ctx, "test", slot), gm = make_buffer(ctx, "test", v_means),
                     gs = make_buffer(ctx, "test", v_scales);
        adam_step_slots(ctx, plain.means, means_a.exp_avg, means_a.exp_avg_sq, gm, slots, n, 3, means_p, t);
        adam_step_slots(ctx, plain.log_scales, scales_a.exp_avg, scales_a.exp_avg_sq, gs, slots, n, 3, scales_p, t);
        const std::vector<float> before = plain_index.cell_bounds();
        plain_index.geometry_moved(ctx, plain.geometry());
        expect_refits(plain_index, before, plain.means.download<float>(3 * n), plain.log_scales.download<float>(3 * n));
        const std::optional<CellCheck> check = fused_index.moved_rows_check(fused.geometry());
        REQUIRE(check.has_value());
        adam_geometry_slots(ctx, SlotTensor{fused.means, means_b, gm, means_p},
                            SlotTensor{fused.log_scales, scales_b, gs, scales_p}, slots, n, t, &*check);
        fused_index.geometry_moved(ctx, fused.geometry(), true);
        REQUIRE(fused.means.download<uint32_t>(3 * n) == plain.means.download<uint32_t>(3 * n));  // the same bits
        REQUIRE(fused.log_scales.download<uint32_t>(3 * n) == plain.log_scales.download<uint32_t>(3 * n));
        // The same cells marked, so the same refitted bounds: the cells each view keeps agree.
        for (const View& view : random_views(h, 8, 30 + t)) {
          const auto a = plain_index.cell_flags(ctx, view.cam, view.params, view.window);
          const auto b = fused_index.cell_flags(ctx, view.cam, view.params, view.window);
          REQUIRE(a == b);
        }
        check_views(fused_index, fused, random_views(h, 4, 40 + t));
      }
      CHECK(fused_index.stats().builds == 1);
      CHECK(fused_index.stats().refits == 3);
    }
    // Moving a model the index was not built for: nothing to check, the next cull rebuilds.
    const SceneBuffers other = upload_scene_buffers(ctx, random_cloud(1000, 8));
    CHECK_FALSE(index.moved_rows_check(other.geometry()).has_value());
  }
  SECTION("after the model changes size (densification) and from a fresh index (resume)") {
    GaussianSet grown = g;
    Rng rng(5);
    for (size_t i = 0; i < g.size(); i += 3) {  // clone a third, with jitter; drop every 10th
      grown.means.insert(grown.means.end(), {g.means[3 * i] + 0.01f, g.means[3 * i + 1], g.means[3 * i + 2]});
      grown.log_scales.insert(grown.log_scales.end(), g.log_scales.begin() + 3 * i, g.log_scales.begin() + 3 * i + 3);
      grown.quats.insert(grown.quats.end(), g.quats.begin() + 4 * i, g.quats.begin() + 4 * i + 4);
      grown.opacity_logits.push_back(0.f);
      grown.sh_coeffs.insert(grown.sh_coeffs.end(), 3, 0.f);
    }
    GaussianSet pruned;
    pruned.sh_degree = 0;
    for (size_t i = 0; i < grown.size(); ++i) {
      if (i % 10 == 9) continue;
      pruned.means.insert(pruned.means.end(), grown.means.begin() + 3 * i, grown.means.begin() + 3 * i + 3);
      pruned.log_scales.insert(pruned.log_scales.end(), grown.log_scales.begin() + 3 * i,
                               grown.log_scales.begin() + 3 * i + 3);
      pruned.quats.insert(pruned.quats.end(), grown.quats.begin() + 4 * i, grown.quats.begin() + 4 * i + 4);
      pruned.opacity_logits.push_back(0.f);
      pruned.sh_coeffs.insert(pruned.sh_coeffs.end(), 3, 0.f);
    }
    const SceneBuffers bigger = upload_scene_buffers(ctx, pruned);
    REQUIRE(bigger.n != scene.n);
    index.geometry_moved(ctx, bigger.geometry());  // another model: no refit, a rebuild at the next cull
    check_views(index, bigger, random_views(pruned, 30, 13));
    CHECK(index.stats().builds == 2);
    CullIndex fresh(true);
    check_views(fresh, bigger, random_views(pruned, 20, 14));
  }
  SECTION("non-finite and huge values") {
    for (size_t i = 0; i < 200; ++i) {
      const size_t k = i * 97 % g.size();
      const float bad[] = {INFINITY, -INFINITY, NAN, 1e35f, -3e38f};
      if (i % 2 == 0)
        g.means[3 * k + i % 3] = bad[i % 5];
      else
        g.log_scales[3 * k + i % 3] = i % 3 == 0 ? 200.f : i % 3 == 1 ? NAN : 60.f;
    }
    scene.means.upload(g.means);
    scene.log_scales.upload(g.log_scales);
    index.model_changed();
    check_views(index, scene, random_views(g, 30, 15));
  }
}

TEST_CASE(
    "a float64 reference of the cell test keeps every cell with a visible Gaussian, the device keeps "
    "every cell the reference keeps",
    "[kernel][cull]") {
  Context& ctx = test::context();
  const GaussianSet g = random_cloud(20000, 21);
  const SceneBuffers scene = upload_scene_buffers(ctx, g);
  CullIndex index(true);
  const std::vector<View> views = random_views(g, 40, 22);
  index.cull(ctx, scene.geometry(), views[0].cam, views[0].params, views[0].window);  // builds
  const std::vector<uint32_t> perm = index.permutation();
  const uint32_t cells = index.stats().cells;
  std::vector<double> lo(3 * cells, INFINITY), hi(3 * cells, -INFINITY), scale(cells, 0.0);
  for (uint32_t s = 0; s < perm.size(); ++s) {
    const uint32_t c = s / kCullCellSize, i = perm[s];
    for (int a = 0; a < 3; ++a) {
      lo[3 * c + a] = std::min(lo[3 * c + a], double(g.means[3 * i + a]));
      hi[3 * c + a] = std::max(hi[3 * c + a], double(g.means[3 * i + a]));
      scale[c] = std::max(scale[c], std::exp(double(g.log_scales[3 * i + a])));
    }
  }
  uint64_t ref_kept = 0, device_kept = 0;
  for (const View& view : views) {
    const VisibleSet brute = cull_visible(ctx, scene.geometry(), view.cam, view.params, view.window);
    const std::vector<uint32_t> device = index.cell_flags(ctx, view.cam, view.params, view.window);
    const PixelRect w = view.window.empty() ? PixelRect{0, 0, view.cam.width, view.cam.height} : view.window;
    std::vector<char> ref(cells), holds_visible(cells, 0);
    for (uint32_t c = 0; c < cells; ++c)
      ref[c] = cell_test_ref(&lo[3 * c], &hi[3 * c], scale[c], view.cam, view.params, w);
    std::vector<uint32_t> cell_of(g.size());
    for (uint32_t s = 0; s < perm.size(); ++s) cell_of[perm[s]] = s / kCullCellSize;
    for (uint32_t i : brute.host) holds_visible[cell_of[i]] = 1;
    for (uint32_t c = 0; c < cells; ++c) {
      if (holds_visible[c]) REQUIRE(ref[c]);
      if (ref[c]) REQUIRE(device[c] == 1u);
      ref_kept += ref[c];
      device_kept += device[c];
    }
  }
  // The device's cells have grown bounds (they are refit only when a Gaussian leaves them) and float slack:
  // they keep somewhat more than the exact test of the tight bounds.
  CHECK(double(device_kept) <= 1.5 * double(ref_kept) + 10);
}
