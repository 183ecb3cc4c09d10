#include "gsscale/orbit.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "gsscale/errors.h"

namespace gss {
namespace {

constexpr double kPi = 3.14159265358979323846;

struct Vec3 {
  double x, y, z;
};
Vec3 sub(Vec3 a, Vec3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
Vec3 cross(Vec3 a, Vec3 b) { return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x}; }
double dot(Vec3 a, Vec3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
double norm(Vec3 a) { return std::sqrt(dot(a, a)); }
Vec3 scale(Vec3 a, double s) { return {a.x * s, a.y * s, a.z * s}; }

}  // namespace

Bounds scene_bounds(const GaussianSet& g) {
  const size_t n = g.size();
  if (n == 0 || g.means.size() != n * 3) throw Error("scene_bounds: empty or inconsistent Gaussian set");
  Bounds b;
  std::vector<float> axis(n);
  const size_t lo_i = static_cast<size_t>(0.01 * static_cast<double>(n - 1));
  const size_t hi_i = static_cast<size_t>(std::ceil(0.99 * static_cast<double>(n - 1)));
  for (int a = 0; a < 3; ++a) {
    for (size_t i = 0; i < n; ++i) axis[i] = g.means[i * 3 + a];
    std::nth_element(axis.begin(), axis.begin() + lo_i, axis.end());
    b.lo[a] = axis[lo_i];
    std::nth_element(axis.begin(), axis.begin() + hi_i, axis.end());
    b.hi[a] = axis[hi_i];
  }
  return b;
}

Camera look_at(const float eye[3], const float target[3], const float up[3], int width, int height,
               float fov_y_deg) {
  const Vec3 e{eye[0], eye[1], eye[2]};
  const Vec3 t{target[0], target[1], target[2]};
  const Vec3 u{up[0], up[1], up[2]};
  Vec3 f = sub(t, e);
  const double dist = norm(f);
  if (!(dist > 0)) throw Error("look_at: eye and target coincide");
  f = scale(f, 1.0 / dist);
  // Camera +X (right) = forward x up; with up = -Y and forward = +Z this is +X, the identity pose.
  Vec3 r = cross(f, u);
  if (norm(r) < 1e-9 * (norm(u) + 1e-30)) {
    // Looking straight along up: any right vector perpendicular to f will do; pick a stable one.
    r = cross(f, std::fabs(f.x) < 0.9 ? Vec3{1, 0, 0} : Vec3{0, 0, 1});
  }
  r = scale(r, 1.0 / norm(r));
  const Vec3 d = cross(f, r);  // camera +Y (down), so that right x down = forward

  Camera cam;
  const Vec3 rows[3] = {r, d, f};
  for (int i = 0; i < 3; ++i) {
    cam.viewmat[i * 4 + 0] = static_cast<float>(rows[i].x);
    cam.viewmat[i * 4 + 1] = static_cast<float>(rows[i].y);
    cam.viewmat[i * 4 + 2] = static_cast<float>(rows[i].z);
    cam.viewmat[i * 4 + 3] = static_cast<float>(-dot(rows[i], e));  // t = -R eye
  }
  cam.viewmat[15] = 1.0f;
  const double half_fov = 0.5 * fov_y_deg * kPi / 180.0;
  cam.fy = static_cast<float>(0.5 * height / std::tan(half_fov));
  cam.fx = cam.fy;
  cam.cx = 0.5f * static_cast<float>(width);
  cam.cy = 0.5f * static_cast<float>(height);
  cam.width = width;
  cam.height = height;
  return cam;
}

namespace {

// `count` cameras around `axis` (unit) through `centre` at `dist`, raised by `elevation` (radians) toward
// the axis, all looking at the centre; camera 0 sits in the direction `back` (unit, across the axis).
std::vector<Camera> ring(Vec3 centre, Vec3 axis, Vec3 back, double dist, double elevation, int count, int width,
                         int height, float fov_y_deg) {
  const Vec3 side = cross(axis, back);
  const float target[3] = {static_cast<float>(centre.x), static_cast<float>(centre.y), static_cast<float>(centre.z)};
  const float up_f[3] = {static_cast<float>(axis.x), static_cast<float>(axis.y), static_cast<float>(axis.z)};
  std::vector<Camera> cams;
  cams.reserve(static_cast<size_t>(std::max(count, 0)));
  for (int i = 0; i < count; ++i) {
    const double az = 2 * kPi * i / count;
    const double a = dist * std::cos(elevation) * std::cos(az), b = dist * std::cos(elevation) * std::sin(az),
                 c = dist * std::sin(elevation);
    const float eye[3] = {static_cast<float>(centre.x + a * back.x + b * side.x + c * axis.x),
                          static_cast<float>(centre.y + a * back.y + b * side.y + c * axis.y),
                          static_cast<float>(centre.z + a * back.z + b * side.z + c * axis.z)};
    cams.push_back(look_at(eye, target, up_f, width, height, fov_y_deg));
  }
  return cams;
}

// The unit part of v across the unit axis, or nothing when v is (nearly) along it.
bool across(Vec3 v, Vec3 axis, Vec3& out) {
  const Vec3 p = sub(v, scale(axis, dot(v, axis)));
  if (norm(p) < 1e-6 * std::max(norm(v), 1e-30)) return false;
  out = scale(p, 1.0 / norm(p));
  return true;
}

void check_ring_arguments(const char* what, int count, int width, int height, float fov_y_deg) {
  if (count < 0 || width <= 0 || height <= 0 || !(fov_y_deg > 0 && fov_y_deg < 180)) {
    throw Error(std::string(what) + ": bad arguments (count " + std::to_string(count) + ", " + std::to_string(width) +
                "x" + std::to_string(height) + ", fov " + std::to_string(fov_y_deg) + ")");
  }
}

double median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + std::ptrdiff_t(v.size() / 2), v.end());
  return v[v.size() / 2];
}

}  // namespace

std::vector<Camera> orbit_cameras(const Bounds& bounds, int count, int width, int height, float fov_y_deg,
                                  float elevation_deg, const std::array<float, 3>& up) {
  check_ring_arguments("orbit_cameras", count, width, height, fov_y_deg);
  const Vec3 centre{0.5 * (bounds.lo[0] + bounds.hi[0]), 0.5 * (bounds.lo[1] + bounds.hi[1]),
                    0.5 * (bounds.lo[2] + bounds.hi[2])};
  const Vec3 half{0.5 * (bounds.hi[0] - bounds.lo[0]), 0.5 * (bounds.hi[1] - bounds.lo[1]),
                  0.5 * (bounds.hi[2] - bounds.lo[2])};
  const double radius = std::max(norm(half), 1e-6);  // enclosing sphere of the box

  // The sphere fits when its angular radius asin(radius / dist) is within the narrower half-FOV.
  const double half_fy = 0.5 * fov_y_deg * kPi / 180.0;
  const double half_fx = std::atan(std::tan(half_fy) * width / height);
  const double half_min = std::min(half_fx, half_fy);
  const double dist = 1.05 * radius / std::sin(half_min);  // 5% margin

  const Vec3 axis{up[0], up[1], up[2]};
  if (!(norm(axis) > 0)) throw Error("orbit_cameras: the up direction is zero");
  const Vec3 u = scale(axis, 1.0 / norm(axis));
  // Azimuth 0 looks from `back`, a fixed direction across the axis: -Z, or -Y (Blender's front view)
  // when the axis is close to Z.
  Vec3 back;
  across(std::fabs(u.z) < 0.9 ? Vec3{0, 0, -1} : Vec3{0, -1, 0}, u, back);
  return ring(centre, u, back, dist, elevation_deg * kPi / 180.0, count, width, height, fov_y_deg);
}

std::vector<Camera> orbit_from_cameras(const std::vector<Camera>& capture, int count, int width, int height) {
  check_ring_arguments("orbit_from_cameras", count, width, height, 60);
  if (capture.size() < 2) throw Error("orbit_from_cameras: needs at least two cameras, got " + std::to_string(capture.size()));
  // Per camera: centre C = -R^T t, viewing direction = row 2 of R, image up = -(row 1 of R).
  std::vector<Vec3> eyes, forwards;
  Vec3 up_sum{0, 0, 0};
  std::vector<double> fovs;
  for (const Camera& c : capture) {
    const auto& m = c.viewmat;
    const Vec3 r0{m[0], m[1], m[2]}, r1{m[4], m[5], m[6]}, r2{m[8], m[9], m[10]};
    const Vec3 t{m[3], m[7], m[11]};
    eyes.push_back(Vec3{-(r0.x * t.x + r1.x * t.y + r2.x * t.z), -(r0.y * t.x + r1.y * t.y + r2.y * t.z),
                        -(r0.z * t.x + r1.z * t.y + r2.z * t.z)});
    forwards.push_back(scale(r2, 1.0 / std::max(norm(r2), 1e-30)));
    up_sum = sub(up_sum, r1);
    fovs.push_back(2 * std::atan(0.5 * c.height / std::max(double(c.fy), 1e-9)) * 180 / kPi);
  }
  // The point nearest every viewing ray (least squares): sum (I - f f^T) p = sum (I - f f^T) C.
  double a[3][3] = {}, b[3] = {};
  for (size_t i = 0; i < eyes.size(); ++i) {
    const double f[3] = {forwards[i].x, forwards[i].y, forwards[i].z}, c[3] = {eyes[i].x, eyes[i].y, eyes[i].z};
    for (int r = 0; r < 3; ++r)
      for (int k = 0; k < 3; ++k) {
        const double p = (r == k ? 1.0 : 0.0) - f[r] * f[k];
        a[r][k] += p;
        b[r] += p * c[k];
      }
  }
  const double det = a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1]) - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0]) +
                     a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0]);
  Vec3 centre{0, 0, 0};
  if (std::fabs(det) > 1e-9 * double(eyes.size() * eyes.size() * eyes.size())) {
    // Cramer's rule on the 3x3 system.
    double sol[3];
    for (int col = 0; col < 3; ++col) {
      double m2[3][3];
      for (int r = 0; r < 3; ++r)
        for (int k = 0; k < 3; ++k) m2[r][k] = k == col ? b[r] : a[r][k];
      sol[col] = (m2[0][0] * (m2[1][1] * m2[2][2] - m2[1][2] * m2[2][1]) -
                  m2[0][1] * (m2[1][0] * m2[2][2] - m2[1][2] * m2[2][0]) +
                  m2[0][2] * (m2[1][0] * m2[2][1] - m2[1][1] * m2[2][0])) / det;
    }
    centre = Vec3{sol[0], sol[1], sol[2]};
  } else {
    // Parallel viewing directions (e.g. an aerial grid) meet nowhere: circle the cameras' mean instead.
    for (const Vec3& e : eyes) centre = Vec3{centre.x + e.x, centre.y + e.y, centre.z + e.z};
    centre = scale(centre, 1.0 / double(eyes.size()));
  }
  if (!(norm(up_sum) > 0)) throw Error("orbit_from_cameras: the cameras' up directions cancel out");
  const Vec3 up = scale(up_sum, 1.0 / norm(up_sum));
  std::vector<double> dists, elevations;
  for (const Vec3& e : eyes) {
    const Vec3 d = sub(e, centre);
    const double len = norm(d);
    if (!(len > 0)) continue;
    dists.push_back(len);
    elevations.push_back(std::asin(std::clamp(dot(d, up) / len, -1.0, 1.0)));
  }
  if (dists.empty()) throw Error("orbit_from_cameras: every camera sits at the orbit centre");
  Vec3 back;
  if (!across(sub(eyes[0], centre), up, back) && !across(Vec3{0, 0, -1}, up, back)) across(Vec3{0, -1, 0}, up, back);
  return ring(centre, up, back, median(dists), median(elevations), count, width, height, float(median(fovs)));
}

}  // namespace gss
