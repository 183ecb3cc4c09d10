// gss::partition_scene and the merge helpers (gsscale/partition.h): the k-d split of the ground plane,
// the margins, and the visibility rule that gives each cell its training views.
#include "gsscale/partition.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <string>

#include "gsscale/errors.h"
#include "train/init.h"

namespace gss {
namespace {

using Vec3 = std::array<double, 3>;
constexpr double kInf = std::numeric_limits<double>::infinity();

double dot(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

// Eigenvectors of a symmetric 3x3 matrix by cyclic Jacobi rotations (fixed sweep order: deterministic),
// as the columns of the returned matrix, sorted by decreasing eigenvalue.
std::array<Vec3, 3> principal_axes(std::array<std::array<double, 3>, 3> a) {
  std::array<std::array<double, 3>, 3> v{{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}};
  for (int sweep = 0; sweep < 50; ++sweep) {
    const double off = a[0][1] * a[0][1] + a[0][2] * a[0][2] + a[1][2] * a[1][2];
    if (off <= 1e-30 * (a[0][0] * a[0][0] + a[1][1] * a[1][1] + a[2][2] * a[2][2]) || off == 0) break;
    for (int p = 0; p < 2; ++p) {
      for (int q = p + 1; q < 3; ++q) {
        if (a[p][q] == 0) continue;
        const double theta = (a[q][q] - a[p][p]) / (2 * a[p][q]);
        const double t = (theta >= 0 ? 1.0 : -1.0) / (std::abs(theta) + std::sqrt(theta * theta + 1));
        const double c = 1 / std::sqrt(t * t + 1), s = t * c;
        for (int k = 0; k < 3; ++k) {  // a <- a J (columns p, q)
          const double akp = a[k][p], akq = a[k][q];
          a[k][p] = c * akp - s * akq;
          a[k][q] = s * akp + c * akq;
        }
        for (int k = 0; k < 3; ++k) {  // a <- J^T a (rows p, q)
          const double apk = a[p][k], aqk = a[q][k];
          a[p][k] = c * apk - s * aqk;
          a[q][k] = s * apk + c * aqk;
        }
        for (int k = 0; k < 3; ++k) {  // v <- v J
          const double vkp = v[k][p], vkq = v[k][q];
          v[k][p] = c * vkp - s * vkq;
          v[k][q] = s * vkp + c * vkq;
        }
      }
    }
  }
  std::array<int, 3> order{0, 1, 2};
  std::stable_sort(order.begin(), order.end(), [&](int i, int j) { return a[i][i] > a[j][j]; });
  std::array<Vec3, 3> axes;
  for (int k = 0; k < 3; ++k) {
    Vec3 e{v[0][order[k]], v[1][order[k]], v[2][order[k]]};
    // A fixed sign: the component of largest magnitude is positive.
    int big = 0;
    for (int c = 1; c < 3; ++c)
      if (std::abs(e[c]) > std::abs(e[big])) big = c;
    if (e[big] < 0)
      for (double& x : e) x = -x;
    axes[k] = e;
  }
  return axes;
}

struct Splitter {
  const std::vector<PlanePoint>& uv;
  std::vector<PartitionCell>& cells;

  // Cuts the region [lo, hi) holding the points `ids` into k cells, appended to `cells` in k-d order
  // (lower side first).
  void split(PlanePoint lo, PlanePoint hi, std::vector<uint32_t> ids, int k) {
    if (k == 1) {
      std::sort(ids.begin(), ids.end());
      PartitionCell c;
      c.core_lo = lo;
      c.core_hi = hi;
      c.core_points = std::move(ids);
      cells.push_back(std::move(c));
      return;
    }
    const int k_low = k / 2, k_high = k - k_low;
    // The wider side first (by the points' extent); the other when every point shares one coordinate there.
    std::array<int, 2> axes{0, 1};
    double extent[2];
    for (int a = 0; a < 2; ++a) {
      double mn = kInf, mx = -kInf;
      for (uint32_t i : ids) {
        mn = std::min(mn, uv[i][a]);
        mx = std::max(mx, uv[i][a]);
      }
      extent[a] = mx - mn;
    }
    if (extent[1] > extent[0]) axes = {1, 0};
    const size_t n = ids.size();
    for (int axis : axes) {
      std::vector<uint32_t> sorted = ids;
      std::sort(sorted.begin(), sorted.end(), [&](uint32_t a, uint32_t b) {
        return uv[a][axis] < uv[b][axis] || (uv[a][axis] == uv[b][axis] && a < b);
      });
      // The count quantile, moved to the nearest place where the coordinate changes (ties stay together)
      // and each side still holds at least one point per cell.
      const size_t want = n * size_t(k_low) / size_t(k);
      size_t best = 0;
      for (size_t j = size_t(k_low); j + size_t(k_high) <= n; ++j) {
        if (!(uv[sorted[j - 1]][axis] < uv[sorted[j]][axis])) continue;
        const auto dist = [&](size_t x) { return x > want ? x - want : want - x; };
        if (best == 0 || dist(j) < dist(best)) best = j;
      }
      if (best == 0) continue;
      const double a = uv[sorted[best - 1]][axis], b = uv[sorted[best]][axis];
      double t = 0.5 * (a + b);
      if (!(a < t && t <= b)) t = b;
      PlanePoint low_hi = hi, high_lo = lo;
      low_hi[axis] = t;
      high_lo[axis] = t;
      std::vector<uint32_t> low(sorted.begin(), sorted.begin() + std::ptrdiff_t(best));
      std::vector<uint32_t> high(sorted.begin() + std::ptrdiff_t(best), sorted.end());
      split(lo, low_hi, std::move(low), k_low);
      split(high_lo, hi, std::move(high), k_high);
      return;
    }
    throw InputError("partition_scene: cannot cut " + std::to_string(n) + " points into " + std::to_string(k) +
                     " cells: too many of them share one position on the ground plane");
  }
};

bool in_box(const PlanePoint& p, const PlanePoint& lo, const PlanePoint& hi) {
  return p[0] >= lo[0] && p[0] <= hi[0] && p[1] >= lo[1] && p[1] <= hi[1];
}

// Which points project inside the view's image, in front of the camera.
std::vector<uint8_t> seen_by(const Camera& cam, const std::vector<std::array<float, 3>>& points) {
  std::vector<uint8_t> seen(points.size(), 0);
  const auto& m = cam.viewmat;
  for (size_t i = 0; i < points.size(); ++i) {
    const double x = points[i][0], y = points[i][1], z = points[i][2];
    const double cx = m[0] * x + m[1] * y + m[2] * z + m[3];
    const double cy = m[4] * x + m[5] * y + m[6] * z + m[7];
    const double cz = m[8] * x + m[9] * y + m[10] * z + m[11];
    if (!(cz > 1e-6)) continue;
    const double px = cam.fx * cx / cz + cam.cx, py = cam.fy * cy / cz + cam.cy;
    seen[i] = px >= 0 && px < cam.width && py >= 0 && py < cam.height;
  }
  return seen;
}

}  // namespace

PlanePoint ScenePartition::plane(const std::array<float, 3>& p) const {
  const Vec3 d{double(p[0]) - origin[0], double(p[1]) - origin[1], double(p[2]) - origin[2]};
  return {dot(d, axis_u), dot(d, axis_v)};
}

bool ScenePartition::in_core(size_t cell, const std::array<float, 3>& p) const {
  const PartitionCell& c = cells.at(cell);
  const PlanePoint q = plane(p);
  return q[0] >= c.core_lo[0] && q[0] < c.core_hi[0] && q[1] >= c.core_lo[1] && q[1] < c.core_hi[1];
}

size_t ScenePartition::core_of(const std::array<float, 3>& p) const {
  for (size_t c = 0; c < cells.size(); ++c)
    if (in_core(c, p)) return c;
  // Only a NaN coordinate falls outside every core (they tile the plane).
  throw InputError("ScenePartition::core_of: the point is in no core (a NaN coordinate?)");
}

ScenePartition partition_scene(const std::vector<std::array<float, 3>>& points, const std::vector<Camera>& cameras,
                               const std::vector<size_t>& train_views, const PartitionOptions& options) {
  if (options.cells < 1)
    throw InputError("PartitionOptions::cells must be >= 1, got " + std::to_string(options.cells));
  if (!(options.margin >= 0.f) || !std::isfinite(options.margin))
    throw InputError("PartitionOptions::margin must be finite and >= 0, got " + std::to_string(options.margin));
  if (!(options.visibility > 0.f && options.visibility <= 1.f))
    throw InputError("PartitionOptions::visibility must be in (0, 1], got " + std::to_string(options.visibility));
  if (points.empty()) throw InputError("partition_scene: the capture has no points to partition");
  if (size_t(options.cells) > points.size())
    throw InputError("partition_scene: " + std::to_string(options.cells) + " cells but only " +
                     std::to_string(points.size()) + " points (PartitionOptions::cells must be at most the points)");
  if (train_views.empty()) throw InputError("partition_scene: no training views");
  for (size_t v : train_views)
    if (v >= cameras.size())
      throw InputError("partition_scene: training view " + std::to_string(v) + " of " +
                       std::to_string(cameras.size()) + " cameras");
  for (const auto& p : points)
    if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2]))
      throw InputError("partition_scene: a point has a NaN or infinite coordinate");

  ScenePartition part;
  part.scene_scale = scene_scale(cameras);
  // The ground plane: the mean and the two principal axes of the points (sums in point order).
  const double n = double(points.size());
  for (const auto& p : points)
    for (int a = 0; a < 3; ++a) part.origin[a] += p[a];
  for (double& o : part.origin) o /= n;
  std::array<std::array<double, 3>, 3> cov{};
  for (const auto& p : points) {
    const Vec3 d{p[0] - part.origin[0], p[1] - part.origin[1], p[2] - part.origin[2]};
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) cov[r][c] += d[r] * d[c];
  }
  const std::array<Vec3, 3> axes = principal_axes(cov);
  part.axis_u = axes[0];
  part.axis_v = axes[1];

  std::vector<PlanePoint> uv(points.size());
  PlanePoint bound_lo{kInf, kInf}, bound_hi{-kInf, -kInf};
  for (size_t i = 0; i < points.size(); ++i) {
    uv[i] = part.plane(points[i]);
    for (int a = 0; a < 2; ++a) {
      bound_lo[a] = std::min(bound_lo[a], uv[i][a]);
      bound_hi[a] = std::max(bound_hi[a], uv[i][a]);
    }
  }
  std::vector<uint32_t> all(points.size());
  std::iota(all.begin(), all.end(), 0u);
  Splitter{uv, part.cells}.split({-kInf, -kInf}, {kInf, kInf}, std::move(all), options.cells);

  // Margins: the core within the points' bounds, grown by `margin` of its extent per side.
  for (PartitionCell& c : part.cells) {
    for (int a = 0; a < 2; ++a) {
      const double lo = std::max(c.core_lo[a], bound_lo[a]), hi = std::min(c.core_hi[a], bound_hi[a]);
      const double grow = double(options.margin) * (hi - lo);
      c.margin_lo[a] = lo - grow;
      c.margin_hi[a] = hi + grow;
    }
    for (uint32_t i = 0; i < uv.size(); ++i)
      if (in_box(uv[i], c.margin_lo, c.margin_hi)) c.points.push_back(i);
  }

  // Views: the share of each view's projected points in each cell (per view, in parallel; exact counts).
  const size_t nv = train_views.size(), nc = part.cells.size();
  std::vector<double> share(nv * nc, 0.0);
  std::vector<size_t> home(nv);  // the core holding the camera centre
  const long long nv_ll = static_cast<long long>(nv);
#pragma omp parallel for schedule(dynamic)
  for (long long j = 0; j < nv_ll; ++j) {
    const Camera& cam = cameras[train_views[size_t(j)]];
    const std::vector<uint8_t> seen = seen_by(cam, points);
    const size_t total = size_t(std::count(seen.begin(), seen.end(), uint8_t(1)));
    for (size_t c = 0; c < nc; ++c) {
      size_t in = 0;
      for (uint32_t i : part.cells[c].points) in += seen[i];
      share[size_t(j) * nc + c] = total > 0 ? double(in) / double(total) : 0.0;
    }
    const std::array<float, 3> centre = camera_centre(cam);
    size_t h = 0;
    for (size_t c = 0; c < nc; ++c)
      if (part.in_core(c, centre)) h = c;
    home[size_t(j)] = h;
  }
  for (size_t j = 0; j < nv; ++j)
    for (size_t c = 0; c < nc; ++c)
      if (home[j] == c || share[j * nc + c] >= double(options.visibility)) part.cells[c].views.push_back(train_views[j]);
  for (size_t c = 0; c < nc; ++c) {
    PartitionCell& cell = part.cells[c];
    if (!cell.views.empty()) continue;
    size_t best = 0;
    for (size_t j = 1; j < nv; ++j)
      if (share[j * nc + c] > share[best * nc + c]) best = j;
    if (!(share[best * nc + c] > 0))
      throw InputError("partition_scene: cell " + std::to_string(c) + " (" + std::to_string(cell.core_points.size()) +
                       " points) is seen by no training view; use fewer cells");
    cell.views.push_back(train_views[best]);
  }
  for (PartitionCell& c : part.cells) std::sort(c.views.begin(), c.views.end());
  return part;
}

ScenePartition partition_scene(const Dataset& dataset, const PartitionOptions& options) {
  return partition_scene(dataset.points().xyz, dataset.cameras(), dataset.train_views(), options);
}

GaussianSet core_gaussians(const ScenePartition& partition, size_t cell, const GaussianSet& model) {
  const size_t K = size_t(sh_coeff_count(model.sh_degree));
  GaussianSet out;
  out.sh_degree = model.sh_degree;
  for (size_t i = 0; i < model.size(); ++i) {
    const std::array<float, 3> mean{model.means[i * 3], model.means[i * 3 + 1], model.means[i * 3 + 2]};
    if (!partition.in_core(cell, mean)) continue;
    out.means.insert(out.means.end(), model.means.begin() + std::ptrdiff_t(i * 3), model.means.begin() + std::ptrdiff_t(i * 3 + 3));
    out.log_scales.insert(out.log_scales.end(), model.log_scales.begin() + std::ptrdiff_t(i * 3),
                          model.log_scales.begin() + std::ptrdiff_t(i * 3 + 3));
    out.quats.insert(out.quats.end(), model.quats.begin() + std::ptrdiff_t(i * 4), model.quats.begin() + std::ptrdiff_t(i * 4 + 4));
    out.opacity_logits.push_back(model.opacity_logits[i]);
    out.sh_coeffs.insert(out.sh_coeffs.end(), model.sh_coeffs.begin() + std::ptrdiff_t(i * K * 3),
                         model.sh_coeffs.begin() + std::ptrdiff_t((i + 1) * K * 3));
  }
  return out;
}

void append_gaussians(GaussianSet& model, const GaussianSet& part) {
  if (model.size() == 0) model.sh_degree = part.sh_degree;
  if (model.sh_degree != part.sh_degree)
    throw Error("append_gaussians: SH degree " + std::to_string(part.sh_degree) + " into a model of degree " +
                std::to_string(model.sh_degree));
  const auto append = [](std::vector<float>& to, const std::vector<float>& from) {
    to.insert(to.end(), from.begin(), from.end());
  };
  append(model.means, part.means);
  append(model.log_scales, part.log_scales);
  append(model.quats, part.quats);
  append(model.opacity_logits, part.opacity_logits);
  append(model.sh_coeffs, part.sh_coeffs);
}

}  // namespace gss
