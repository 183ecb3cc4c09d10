// Initialisation from SfM points. The neighbour search is a k-d tree over an index array (median split
// on the widest axis), so a million-point cloud initialises in about a second instead of the hours an
// all-pairs search would take.
#include "train/init.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <string>

#include "gsscale/errors.h"

namespace gss {
namespace {

constexpr double kSHC0 = 0.28209479177387814;
constexpr float kMinDistance = 1e-7f;

using Point = std::array<float, 3>;

// Implicit k-d tree: idx[lo, hi) is a subtree whose root is idx[mid], mid = (lo + hi) / 2, split on
// axis[mid]; left subtree idx[lo, mid), right idx[mid + 1, hi).
class KdTree {
 public:
  explicit KdTree(const std::vector<Point>& pts) : pts_(pts), idx_(pts.size()), axis_(pts.size(), 0) {
    for (size_t i = 0; i < idx_.size(); ++i) idx_[i] = static_cast<uint32_t>(i);
    build(0, idx_.size());
  }

  // Squared distances of the k nearest points other than `self` (ascending; k <= kMaxK). Returns how
  // many were found (fewer than k only when the cloud is that small).
  static constexpr int kMaxK = 16;
  int nearest(uint32_t self, int k, double* best) const {
    int count = 0;
    search(0, idx_.size(), pts_[self], self, k, best, count);
    return count;
  }

 private:
  void build(size_t lo, size_t hi) {
    if (hi - lo <= 1) return;
    float mn[3] = {std::numeric_limits<float>::max(), std::numeric_limits<float>::max(),
                   std::numeric_limits<float>::max()};
    float mx[3] = {-mn[0], -mn[1], -mn[2]};
    for (size_t i = lo; i < hi; ++i) {
      const Point& p = pts_[idx_[i]];
      for (int a = 0; a < 3; ++a) {
        mn[a] = std::min(mn[a], p[a]);
        mx[a] = std::max(mx[a], p[a]);
      }
    }
    int axis = 0;
    for (int a = 1; a < 3; ++a) {
      if (mx[a] - mn[a] > mx[axis] - mn[axis]) axis = a;
    }
    const size_t mid = (lo + hi) / 2;
    std::nth_element(idx_.begin() + lo, idx_.begin() + mid, idx_.begin() + hi,
                     [&](uint32_t a, uint32_t b) { return pts_[a][axis] < pts_[b][axis]; });
    axis_[mid] = static_cast<uint8_t>(axis);
    build(lo, mid);
    build(mid + 1, hi);
  }

  void search(size_t lo, size_t hi, const Point& q, uint32_t self, int k, double* best, int& count) const {
    if (lo >= hi) return;
    const size_t mid = (lo + hi) / 2;
    const uint32_t id = idx_[mid];
    const Point& p = pts_[id];
    if (id != self) {
      const double dx = double(q[0]) - p[0], dy = double(q[1]) - p[1], dz = double(q[2]) - p[2];
      const double d2 = dx * dx + dy * dy + dz * dz;
      if (count < k || d2 < best[count - 1]) {
        int j = count < k ? count++ : k - 1;  // sorted insertion into the k best
        while (j > 0 && best[j - 1] > d2) {
          best[j] = best[j - 1];
          --j;
        }
        best[j] = d2;
      }
    }
    const int axis = axis_[mid];
    const double diff = double(q[axis]) - p[axis];
    const bool left_first = diff < 0;
    if (left_first) {
      search(lo, mid, q, self, k, best, count);
    } else {
      search(mid + 1, hi, q, self, k, best, count);
    }
    // The far side can only help if the splitting plane is closer than the current k-th best.
    if (count < k || diff * diff < best[count - 1]) {
      if (left_first) {
        search(mid + 1, hi, q, self, k, best, count);
      } else {
        search(lo, mid, q, self, k, best, count);
      }
    }
  }

  const std::vector<Point>& pts_;
  std::vector<uint32_t> idx_;
  std::vector<uint8_t> axis_;
};

}  // namespace

std::vector<float> neighbour_distances(const std::vector<Point>& xyz, int k) {
  if (k < 1 || k > KdTree::kMaxK) throw Error("neighbour_distances: k must be in 1..16");
  if (xyz.size() > std::numeric_limits<uint32_t>::max()) throw Error("neighbour_distances: too many points");
  std::vector<float> out(xyz.size(), 1.0f);  // [N]
  if (xyz.size() < 2) return out;
  const KdTree tree(xyz);
  const long long n = static_cast<long long>(xyz.size());
#pragma omp parallel for schedule(static)
  for (long long i = 0; i < n; ++i) {
    double best[KdTree::kMaxK];
    const int found = tree.nearest(static_cast<uint32_t>(i), k, best);
    double sum = 0;
    for (int j = 0; j < found; ++j) sum += best[j];
    const float d = static_cast<float>(std::sqrt(sum / found));
    out[static_cast<size_t>(i)] = std::max(d, kMinDistance);
  }
  return out;
}

GaussianSet init_from_points(const std::vector<Point>& xyz, const std::vector<std::array<uint8_t, 3>>& rgb,
                             int sh_degree, float init_opacity) {
  if (xyz.empty()) throw InputError("init_from_points: the point cloud is empty (the COLMAP model has no points)");
  if (rgb.size() != xyz.size()) {
    throw InputError("init_from_points: " + std::to_string(xyz.size()) + " points but " +
                     std::to_string(rgb.size()) + " colours");
  }
  if (sh_degree < 0 || sh_degree > 3) throw InputError("init_from_points: sh_degree must be 0..3");
  if (!(init_opacity > 0.0f && init_opacity < 1.0f)) throw InputError("init_from_points: init_opacity must be in (0, 1)");
  for (size_t i = 0; i < xyz.size(); ++i) {
    if (!std::isfinite(xyz[i][0]) || !std::isfinite(xyz[i][1]) || !std::isfinite(xyz[i][2])) {
      throw InputError("init_from_points: point " + std::to_string(i) + " has a non-finite coordinate");
    }
  }
  const std::vector<float> dist = neighbour_distances(xyz, 3);
  GaussianSet g;
  g.sh_degree = sh_degree;
  const size_t n = xyz.size();
  g.resize(n);
  const int K = sh_coeff_count(sh_degree);
  std::fill(g.sh_coeffs.begin(), g.sh_coeffs.end(), 0.0f);
  const float logit = std::log(init_opacity / (1.0f - init_opacity));
  for (size_t i = 0; i < n; ++i) {
    const float ls = std::log(dist[i]);
    for (int a = 0; a < 3; ++a) {
      g.means[i * 3 + a] = xyz[i][a];
      g.log_scales[i * 3 + a] = ls;
      // sh_coeffs is [N, K, 3]: coefficient 0 (DC) of point i starts at i * K * 3.
      g.sh_coeffs[i * K * 3 + a] = static_cast<float>((rgb[i][a] / 255.0 - 0.5) / kSHC0);
    }
    g.quats[i * 4 + 0] = 1.0f;
    g.quats[i * 4 + 1] = g.quats[i * 4 + 2] = g.quats[i * 4 + 3] = 0.0f;
    g.opacity_logits[i] = logit;
  }
  return g;
}

std::array<float, 3> camera_centre(const Camera& c) {
  const auto& m = c.viewmat;  // row-major [R t; 0 1]
  std::array<float, 3> out{};
  for (int j = 0; j < 3; ++j) {
    double s = 0;
    for (int r = 0; r < 3; ++r) s += double(m[r * 4 + j]) * m[r * 4 + 3];  // (R^T t)_j
    out[j] = static_cast<float>(-s);
  }
  return out;
}

float scene_scale(const std::vector<Camera>& cameras) {
  if (cameras.empty()) throw InputError("scene_scale: no cameras");
  std::vector<std::array<float, 3>> c;
  c.reserve(cameras.size());
  double mean[3] = {0, 0, 0};
  for (const Camera& cam : cameras) {
    c.push_back(camera_centre(cam));
    for (int a = 0; a < 3; ++a) mean[a] += c.back()[a];
  }
  for (double& m : mean) m /= static_cast<double>(c.size());
  double max_d = 0;
  for (const auto& p : c) {
    const double dx = p[0] - mean[0], dy = p[1] - mean[1], dz = p[2] - mean[2];
    max_d = std::max(max_d, std::sqrt(dx * dx + dy * dy + dz * dz));
  }
  return static_cast<float>(1.1 * max_d);
}

std::vector<std::array<float, 3>> random_points_in_bounds(size_t n, const std::array<float, 3>& lo,
                                                          const std::array<float, 3>& hi, uint64_t seed) {
  for (int a = 0; a < 3; ++a) {
    if (!(hi[a] >= lo[a]) || !std::isfinite(lo[a]) || !std::isfinite(hi[a])) {
      throw InputError("random_points_in_bounds: bounds must be finite with lo <= hi");
    }
  }
  std::mt19937_64 rng(seed);
  std::vector<std::array<float, 3>> out(n);  // [n, 3]
  for (auto& p : out) {
    for (int a = 0; a < 3; ++a) {
      const double u = static_cast<double>(rng() >> 11) * (1.0 / 9007199254740992.0);  // [0, 1), 53 bits
      p[a] = static_cast<float>(lo[a] + u * (double(hi[a]) - lo[a]));
    }
  }
  return out;
}

PointCloud random_point_cloud(size_t n, const std::array<float, 3>& lo, const std::array<float, 3>& hi,
                              uint64_t seed) {
  PointCloud cloud;
  cloud.xyz = random_points_in_bounds(n, lo, hi, seed);
  // A second stream, so the colours do not repeat the positions' bits.
  std::mt19937_64 rng(seed ^ 0x6a09e667f3bcc909ull);
  cloud.rgb.resize(n);  // [n, 3]
  for (auto& c : cloud.rgb)
    for (uint8_t& v : c) v = static_cast<uint8_t>(rng() >> 56);
  return cloud;
}

std::array<float, 3> camera_focus(const std::vector<Camera>& cameras) {
  if (cameras.empty()) throw InputError("camera_focus: no cameras");
  // Least squares over the optical axes: sum_i (I - d_i d_i^T) (p - c_i) = 0, d_i the camera's +Z in
  // world coordinates (row 2 of R). A small pull towards the centres' mean keeps it defined when the
  // axes are near parallel, where it then lies among the cameras.
  const size_t n = cameras.size();
  double A[3][3] = {}, b[3] = {}, mean[3] = {};
  for (const Camera& cam : cameras) {
    const std::array<float, 3> c = camera_centre(cam);
    double d[3];
    for (int k = 0; k < 3; ++k) d[k] = cam.viewmat[size_t(8 + k)];
    const double len = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    for (int i = 0; i < 3; ++i) {
      mean[i] += double(c[size_t(i)]) / double(n);
      for (int j = 0; j < 3; ++j) {
        const double m = (i == j ? 1.0 : 0.0) - d[i] * d[j] / (len * len);
        A[i][j] += m;
        b[i] += m * c[size_t(j)];
      }
    }
  }
  const double ridge = 1e-3 * double(n);
  for (int i = 0; i < 3; ++i) {
    A[i][i] += ridge;
    b[i] += ridge * mean[i];
  }
  // Cramer's rule on the 3x3 (symmetric positive definite with the ridge).
  auto det3 = [](const double M[3][3]) {
    return M[0][0] * (M[1][1] * M[2][2] - M[1][2] * M[2][1]) - M[0][1] * (M[1][0] * M[2][2] - M[1][2] * M[2][0]) +
           M[0][2] * (M[1][0] * M[2][1] - M[1][1] * M[2][0]);
  };
  const double det = det3(A);
  std::array<float, 3> p{};
  for (int k = 0; k < 3; ++k) {
    double M[3][3];
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) M[i][j] = j == k ? b[i] : A[i][j];
    p[size_t(k)] = static_cast<float>(det3(M) / det);
  }
  // Cameras looking outwards (or away from each other) have no common focus in front of them.
  size_t in_front = 0;
  for (const Camera& cam : cameras) {
    const auto& v = cam.viewmat;
    if (v[8] * p[0] + v[9] * p[1] + v[10] * p[2] + v[11] > 0) ++in_front;
  }
  if (2 * in_front < n) return {float(mean[0]), float(mean[1]), float(mean[2])};
  return p;
}

std::pair<std::array<float, 3>, std::array<float, 3>> random_init_box(const std::vector<Camera>& cameras,
                                                                      float extent) {
  if (cameras.empty()) throw InputError("random initialisation: no cameras");
  if (!(extent > 0.0f) || !std::isfinite(extent))
    throw InputError("the random initialisation's extent must be a positive number, got " + std::to_string(extent));
  const std::array<float, 3> focus = camera_focus(cameras);
  std::vector<double> dist;
  for (const Camera& cam : cameras) {
    const std::array<float, 3> c = camera_centre(cam);
    double s = 0;
    for (int a = 0; a < 3; ++a) s += (double(c[size_t(a)]) - focus[size_t(a)]) * (double(c[size_t(a)]) - focus[size_t(a)]);
    dist.push_back(std::sqrt(s));
  }
  std::nth_element(dist.begin(), dist.begin() + dist.size() / 2, dist.end());
  const double half = extent * dist[dist.size() / 2];
  if (!(half > 0) || !std::isfinite(half))
    throw InputError("random initialisation: the cameras are where they look (no distance to size a box by)");
  std::array<float, 3> lo, hi;
  for (int a = 0; a < 3; ++a) {
    lo[size_t(a)] = static_cast<float>(focus[size_t(a)] - half);
    hi[size_t(a)] = static_cast<float>(focus[size_t(a)] + half);
  }
  return {lo, hi};
}

}  // namespace gss
