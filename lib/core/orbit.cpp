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

std::vector<Camera> orbit_cameras(const Bounds& bounds, int count, int width, int height, float fov_y_deg,
                                  float elevation_deg, const std::array<float, 3>& up) {
  if (count < 0 || width <= 0 || height <= 0 || !(fov_y_deg > 0 && fov_y_deg < 180)) {
    throw Error("orbit_cameras: bad arguments (count " + std::to_string(count) + ", " + std::to_string(width) +
                "x" + std::to_string(height) + ", fov " + std::to_string(fov_y_deg) + ")");
  }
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
  // when the axis is close to Z. `side` completes the basis so azimuth turns the same way for any axis.
  const Vec3 back_ref = std::fabs(u.z) < 0.9 ? Vec3{0, 0, -1} : Vec3{0, -1, 0};
  Vec3 back = sub(back_ref, scale(u, dot(back_ref, u)));
  back = scale(back, 1.0 / norm(back));
  const Vec3 side = cross(u, back);

  const double el = elevation_deg * kPi / 180.0;
  const float target[3] = {static_cast<float>(centre.x), static_cast<float>(centre.y),
                           static_cast<float>(centre.z)};
  const float up_f[3] = {static_cast<float>(u.x), static_cast<float>(u.y), static_cast<float>(u.z)};
  std::vector<Camera> cams;
  cams.reserve(static_cast<size_t>(count));
  for (int i = 0; i < count; ++i) {
    const double az = 2 * kPi * i / count;
    const double a = dist * std::cos(el) * std::cos(az), b = dist * std::cos(el) * std::sin(az),
                 c = dist * std::sin(el);
    const float eye[3] = {static_cast<float>(centre.x + a * back.x + b * side.x + c * u.x),
                          static_cast<float>(centre.y + a * back.y + b * side.y + c * u.y),
                          static_cast<float>(centre.z + a * back.z + b * side.z + c * u.z)};
    cams.push_back(look_at(eye, target, up_f, width, height, fov_y_deg));
  }
  return cams;
}

}  // namespace gss
