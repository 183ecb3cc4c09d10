// gss::partition_scene (gsscale/partition.h): the cores tile the points, margins hold what they should,
// every training view lands in a cell, the visibility rule, determinism, and the inputs it refuses.
#include <catch2/catch.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <vector>

#include "gsscale/errors.h"
#include "gsscale/partition.h"

using Catch::Matchers::Contains;
using P3 = std::array<float, 3>;

namespace {

// Points uniform on a 10 x 6 ground (z up, a little relief), from a fixed LCG: distinct coordinates.
std::vector<P3> ground_points(size_t n) {
  uint64_t s = 12345;
  auto next = [&] {
    s = s * 6364136223846793005ull + 1442695040888963407ull;
    return double(s >> 11) / double(1ull << 53);
  };
  std::vector<P3> p(n);
  for (P3& q : p) q = {float(10 * next()), float(6 * next()), float(0.1 * next())};
  return p;
}

// A pinhole camera at `c` looking at `target` (world z up), 64 x 48, about 60 degrees wide.
gss::Camera look_at(P3 c, P3 target) {
  const auto sub = [](P3 a, P3 b) { return P3{a[0] - b[0], a[1] - b[1], a[2] - b[2]}; };
  const auto cross = [](P3 a, P3 b) {
    return P3{a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
  };
  const auto unit = [](P3 a) {
    const float l = std::sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
    return P3{a[0] / l, a[1] / l, a[2] / l};
  };
  const P3 f = unit(sub(target, c));
  const P3 up = std::abs(f[2]) > 0.99f ? P3{0, 1, 0} : P3{0, 0, 1};
  const P3 x = unit(cross(f, up)), y = cross(f, x);
  gss::Camera cam;
  const P3 rows[3] = {x, y, f};
  for (int r = 0; r < 3; ++r) {
    for (int k = 0; k < 3; ++k) cam.viewmat[r * 4 + k] = rows[r][k];
    cam.viewmat[r * 4 + 3] = -(rows[r][0] * c[0] + rows[r][1] * c[1] + rows[r][2] * c[2]);
  }
  cam.viewmat[15] = 1;
  cam.width = 64;
  cam.height = 48;
  cam.fx = cam.fy = 55;
  cam.cx = 32;
  cam.cy = 24;
  return cam;
}

// A 5 x 3 grid of cameras 3 above the ground looking straight down, each seeing about 3.5 x 2.6 of it.
std::vector<gss::Camera> overhead_cameras() {
  std::vector<gss::Camera> cams;
  for (int j = 0; j < 3; ++j)
    for (int i = 0; i < 5; ++i) {
      const P3 c{1.f + 2.f * float(i), 1.f + 2.f * float(j), 3.f};
      cams.push_back(look_at(c, {c[0], c[1], 0.f}));
    }
  return cams;
}

std::vector<size_t> all_views(size_t n) {
  std::vector<size_t> v(n);
  for (size_t i = 0; i < n; ++i) v[i] = i;
  return v;
}

// The partition of `points` into `cells` with the overhead cameras, every one a training view.
gss::ScenePartition cut(const std::vector<P3>& points, int cells, float margin = 0.2f) {
  const std::vector<gss::Camera> cams = overhead_cameras();
  gss::PartitionOptions o;
  o.cells = cells;
  o.margin = margin;
  return gss::partition_scene(points, cams, all_views(cams.size()), o);
}

bool contains(const std::vector<uint32_t>& sorted, uint32_t i) { return std::binary_search(sorted.begin(), sorted.end(), i); }

}  // namespace

TEST_CASE("partition: every point lies in exactly one core, and the cores hold equal counts", "[unit]") {
  const std::vector<P3> points = ground_points(999);
  for (int cells : {1, 2, 3, 4, 5, 7, 8}) {
    INFO(cells << " cells");
    const gss::ScenePartition part = cut(points, cells);
    REQUIRE(part.cells.size() == size_t(cells));
    std::vector<int> owners(points.size(), 0);
    size_t smallest = points.size(), largest = 0;
    for (size_t c = 0; c < part.cells.size(); ++c) {
      const gss::PartitionCell& cell = part.cells[c];
      smallest = std::min(smallest, cell.core_points.size());
      largest = std::max(largest, cell.core_points.size());
      for (uint32_t i : cell.core_points) {
        owners[i] += 1;
        CHECK(part.in_core(c, points[i]));
      }
    }
    for (size_t i = 0; i < points.size(); ++i) {
      REQUIRE(owners[i] == 1);
      size_t in = 0;
      for (size_t c = 0; c < part.cells.size(); ++c) in += part.in_core(c, points[i]);
      REQUIRE(in == 1);
      CHECK(part.cells[part.core_of(points[i])].core_points.size() > 0);
    }
    CHECK(largest - smallest <= 1);  // distinct coordinates: the count quantiles are exact
  }
  // A Gaussian mean anywhere on the plane, far outside the points too, has one core.
  const gss::ScenePartition part = cut(points, 4);
  for (const P3 p : {P3{-100, -100, 5}, P3{100, 3, -7}, P3{5, 1e6f, 0}}) {
    size_t in = 0;
    for (size_t c = 0; c < part.cells.size(); ++c) in += part.in_core(c, p);
    CHECK(in == 1);
  }
}

TEST_CASE("partition: the ground plane is the points' two principal axes", "[unit]") {
  const gss::ScenePartition part = cut(ground_points(500), 2);
  // The ground is 10 wide in x, 6 in y, 0.1 in z: u is x, v is y (signs fixed positive).
  CHECK(part.axis_u[0] == Approx(1).margin(1e-3));
  CHECK(part.axis_v[1] == Approx(1).margin(1e-3));
  CHECK(std::abs(part.axis_u[2]) < 1e-2);
  CHECK(std::abs(part.axis_v[2]) < 1e-2);
  // Two cells cut across the wider side (x) at the median.
  REQUIRE(part.cells.size() == 2);
  CHECK(std::isinf(part.cells[0].core_lo[0]));
  CHECK(part.cells[0].core_hi[0] == part.cells[1].core_lo[0]);
  CHECK(part.cells[0].core_hi[0] == Approx(0.0).margin(0.5));  // the median of x about the mean, about 5
}

TEST_CASE("partition: margins grow each core by the fraction of its extent and hold every point inside", "[unit]") {
  const std::vector<P3> points = ground_points(800);
  for (float margin : {0.f, 0.2f, 0.5f}) {
    INFO("margin " << margin);
    const gss::ScenePartition part = cut(points, 4, margin);
    double lo[2] = {1e30, 1e30}, hi[2] = {-1e30, -1e30};
    for (const P3& p : points) {
      const gss::PlanePoint q = part.plane(p);
      for (int a = 0; a < 2; ++a) {
        lo[a] = std::min(lo[a], q[a]);
        hi[a] = std::max(hi[a], q[a]);
      }
    }
    for (const gss::PartitionCell& cell : part.cells) {
      for (int a = 0; a < 2; ++a) {
        const double clo = std::max(cell.core_lo[a], lo[a]), chi = std::min(cell.core_hi[a], hi[a]);
        CHECK(cell.margin_lo[a] == Approx(clo - margin * (chi - clo)));
        CHECK(cell.margin_hi[a] == Approx(chi + margin * (chi - clo)));
      }
      for (uint32_t i : cell.core_points) CHECK(contains(cell.points, i));
      for (uint32_t i = 0; i < points.size(); ++i) {
        const gss::PlanePoint q = part.plane(points[i]);
        const bool inside = q[0] >= cell.margin_lo[0] && q[0] <= cell.margin_hi[0] && q[1] >= cell.margin_lo[1] &&
                            q[1] <= cell.margin_hi[1];
        REQUIRE(contains(cell.points, i) == inside);
      }
      if (margin == 0.f) CHECK(cell.points == cell.core_points);
      if (margin == 0.5f) CHECK(cell.points.size() > cell.core_points.size() * 3 / 2);
    }
  }
}

TEST_CASE("partition: every training view is in a cell, held-out views in none, oblique views join the cell they see",
          "[unit]") {
  const std::vector<P3> points = ground_points(900);
  std::vector<gss::Camera> cams = overhead_cameras();
  // View 15: from above the left half (x = 2), looking obliquely at the right half (x = 8).
  cams.push_back(look_at({2, 3, 2}, {8, 3, 0}));
  // View 16: held out.
  cams.push_back(look_at({5, 3, 3}, {5, 3, 0}));
  std::vector<size_t> train = all_views(16);
  gss::PartitionOptions o;
  o.cells = 2;
  const gss::ScenePartition part = gss::partition_scene(points, cams, train, o);
  std::vector<int> cells_of(cams.size(), 0);
  for (const gss::PartitionCell& cell : part.cells) {
    CHECK(std::is_sorted(cell.views.begin(), cell.views.end()));
    for (size_t v : cell.views) cells_of[v] += 1;
  }
  for (size_t v = 0; v < 16; ++v) CHECK(cells_of[v] >= 1);
  CHECK(cells_of[16] == 0);
  // The oblique view's camera is in cell 0's core; it sees mostly cell 1: in both.
  const auto has = [&](size_t c, size_t v) {
    return std::binary_search(part.cells[c].views.begin(), part.cells[c].views.end(), v);
  };
  CHECK(has(0, 15));
  CHECK(has(1, 15));
  // An overhead view at the far left edge (x = 1) sees only cell 0's points: not cell 1's.
  CHECK(has(0, 0));
  CHECK_FALSE(has(1, 0));
  // A stricter threshold never adds views.
  o.visibility = 0.9f;
  const gss::ScenePartition strict = gss::partition_scene(points, cams, train, o);
  for (size_t c = 0; c < 2; ++c) CHECK(strict.cells[c].views.size() <= part.cells[c].views.size());
}

TEST_CASE("partition: the same input gives the same partition", "[unit]") {
  const std::vector<P3> points = ground_points(700);
  const gss::ScenePartition a = cut(points, 5), b = cut(points, 5);
  CHECK(a.origin == b.origin);
  CHECK(a.axis_u == b.axis_u);
  CHECK(a.axis_v == b.axis_v);
  CHECK(a.scene_scale == b.scene_scale);
  REQUIRE(a.cells.size() == b.cells.size());
  for (size_t c = 0; c < a.cells.size(); ++c) {
    CHECK(a.cells[c].core_lo == b.cells[c].core_lo);
    CHECK(a.cells[c].core_hi == b.cells[c].core_hi);
    CHECK(a.cells[c].margin_lo == b.cells[c].margin_lo);
    CHECK(a.cells[c].margin_hi == b.cells[c].margin_hi);
    CHECK(a.cells[c].points == b.cells[c].points);
    CHECK(a.cells[c].views == b.cells[c].views);
  }
}

TEST_CASE("partition: degenerate inputs: one point, more cells than points, one position, bad options", "[unit]") {
  const std::vector<gss::Camera> cams = overhead_cameras();
  const std::vector<size_t> train = all_views(cams.size());
  gss::PartitionOptions o;
  o.cells = 1;
  const gss::ScenePartition one = gss::partition_scene({P3{5, 3, 0}}, cams, train, o);
  REQUIRE(one.cells.size() == 1);
  CHECK(one.cells[0].core_points == std::vector<uint32_t>{0});
  CHECK(one.cells[0].views.size() == cams.size());  // every camera is in the one core
  o.cells = 2;
  CHECK_THROWS_AS(gss::partition_scene({P3{5, 3, 0}}, cams, train, o), gss::InputError);
  CHECK_THROWS_WITH(gss::partition_scene(ground_points(3), cams, train, [] {
                      gss::PartitionOptions p;
                      p.cells = 4;
                      return p;
                    }()),
                    Contains("4 cells but only 3 points"));
  CHECK_THROWS_WITH(gss::partition_scene(std::vector<P3>(10, P3{5, 3, 0}), cams, train, o),
                    Contains("share one position"));
  CHECK_THROWS_WITH(gss::partition_scene({}, cams, train, o), Contains("no points"));
  CHECK_THROWS_WITH(gss::partition_scene(ground_points(10), cams, {}, o), Contains("no training views"));
  o.cells = 0;
  CHECK_THROWS_WITH(gss::partition_scene(ground_points(10), cams, train, o), Contains("PartitionOptions::cells"));
  o.cells = 2;
  o.visibility = 0.f;
  CHECK_THROWS_WITH(gss::partition_scene(ground_points(10), cams, train, o), Contains("PartitionOptions::visibility"));
  o.visibility = 0.25f;
  o.margin = -1.f;
  CHECK_THROWS_WITH(gss::partition_scene(ground_points(10), cams, train, o), Contains("PartitionOptions::margin"));
}

TEST_CASE("partition: the cells' core Gaussians, appended, hold every Gaussian once", "[unit]") {
  const std::vector<P3> points = ground_points(600);
  const gss::ScenePartition part = cut(points, 3);
  gss::GaussianSet model;
  model.sh_degree = 1;
  model.resize(points.size() + 2);
  for (size_t i = 0; i < model.size(); ++i) {
    const P3 p = i < points.size() ? points[i] : P3{-50.f + 100.f * float(i % 2), 2, 0};  // two far outside
    for (int a = 0; a < 3; ++a) model.means[i * 3 + a] = p[a];
    model.opacity_logits[i] = float(i);
    for (int k = 0; k < 12; ++k) model.sh_coeffs[i * 12 + k] = float(i) + 0.01f * float(k);
  }
  gss::GaussianSet merged;
  for (size_t c = 0; c < part.cells.size(); ++c) gss::append_gaussians(merged, gss::core_gaussians(part, c, model));
  REQUIRE(merged.size() == model.size());
  CHECK(merged.sh_degree == 1);
  std::vector<int> seen(model.size(), 0);
  for (size_t i = 0; i < merged.size(); ++i) {
    const size_t id = size_t(merged.opacity_logits[i]);
    seen[id] += 1;
    CHECK(merged.sh_coeffs[i * 12 + 11] == model.sh_coeffs[id * 12 + 11]);
    CHECK(merged.means[i * 3 + 1] == model.means[id * 3 + 1]);
  }
  CHECK(std::all_of(seen.begin(), seen.end(), [](int s) { return s == 1; }));
  gss::GaussianSet other;
  other.sh_degree = 3;
  other.resize(1);
  CHECK_THROWS_AS(gss::append_gaussians(merged, other), gss::Error);
}
