#include "synth/capture.h"

#include <algorithm>
#include <cmath>

#include "synth/rng.h"

namespace gss::synth {
namespace {

constexpr double kPi = 3.14159265358979323846;
const Vec3 kUp{0, -1, 0};

// Object: a Fibonacci spiral over the upper part of a sphere around the object, all looking at it.
std::vector<Pose> object_rig(const Scene& s, int views, uint64_t seed, double fov_y_deg) {
  Rng r(hash_of(seed, 11));
  const Vec3 centre = 0.5 * (s.lo + s.hi);
  const double radius = 0.5 * length(s.hi - s.lo);
  const double dist = 0.85 * radius / std::sin(0.5 * fov_y_deg * kPi / 180);
  std::vector<Pose> poses;
  const double golden = kPi * (3 - std::sqrt(5.0));
  for (int i = 0; i < views; ++i) {
    // Elevation from 30 to 75 degrees above the turntable, evenly in sin(elevation). Lower views would see
    // the background at infinity, which a Gaussian model can only fake with floaters near other cameras.
    const double f = (i + 0.5) / views;
    const double el = std::asin(std::sin(30 * kPi / 180) + f * (std::sin(75 * kPi / 180) - std::sin(30 * kPi / 180)));
    const double az = i * golden + r.uniform(-0.05, 0.05);
    const Vec3 eye = centre + Vec3{std::cos(el) * std::cos(az), -std::sin(el), std::cos(el) * std::sin(az)} * dist;
    poses.push_back(look_from(eye, centre, kUp));
  }
  return poses;
}

// Room: standing points near the middle at eye height, looking outward at evenly spread headings.
std::vector<Pose> room_rig(const Scene& s, int views, uint64_t seed) {
  Rng r(hash_of(seed, 12));
  std::vector<Pose> poses;
  const Vec3 mid = 0.5 * (s.lo + s.hi);
  for (int i = 0; i < views; ++i) {
    const Vec3 eye{mid.x + r.uniform(-1.2, 1.2), -r.uniform(1.3, 1.9), mid.z + r.uniform(-0.8, 0.8)};
    const double yaw = 2 * kPi * (i + r.uniform(-0.2, 0.2)) / views, pitch = r.uniform(-0.35, 0.15);
    const Vec3 dir{std::cos(pitch) * std::cos(yaw), -std::sin(pitch), std::cos(pitch) * std::sin(yaw)};
    poses.push_back(look_from(eye, eye + dir, kUp));
  }
  return poses;
}

// City: a low flight grid over the city; each grid stop looks straight down or 40 degrees off nadir
// toward one of four headings, so every part of the city gets nadir and oblique coverage.
std::vector<Pose> aerial_rig(const Scene& s, int views, uint64_t seed) {
  Rng r(hash_of(seed, 13));
  const double ex = s.hi.x - s.lo.x, ez = s.hi.z - s.lo.z;
  const double top = -s.lo.y;  // the tallest building
  const double altitude = std::max(45.0, top + 25.0);
  const int nx = std::max(1, static_cast<int>(std::round(std::sqrt(views * ex / ez))));
  const int nz = (views + nx - 1) / nx;
  std::vector<Pose> poses;
  for (int i = 0; i < views; ++i) {
    const int gx = i % nx, gz = i / nx;
    const Vec3 eye{s.lo.x + (gx + 0.5) / nx * ex + r.uniform(-2, 2), -(altitude + r.uniform(-3, 3)),
                   s.lo.z + (gz + 0.5) / nz * ez + r.uniform(-2, 2)};
    const int kind = i % 5;
    if (kind == 0) {
      // Nadir: image "up" points along -Z in the world, any fixed choice works.
      poses.push_back(look_from(eye, eye + Vec3{0, 1, 0}, Vec3{0, 0, -1}));
    } else {
      const double heading = (kind - 1) * kPi / 2 + r.uniform(-0.2, 0.2), tilt = 40 * kPi / 180;
      double hx = std::cos(heading), hz = std::sin(heading);
      // Obliques at the edge of the flight grid turn back toward the city instead of looking past it.
      const double reach = altitude * std::tan(tilt);
      if (eye.x + hx * reach < s.lo.x || eye.x + hx * reach > s.hi.x) hx = -hx;
      if (eye.z + hz * reach < s.lo.z || eye.z + hz * reach > s.hi.z) hz = -hz;
      const Vec3 dir{std::sin(tilt) * hx, std::cos(tilt), std::sin(tilt) * hz};
      poses.push_back(look_from(eye, eye + dir, kUp));
    }
  }
  return poses;
}

}  // namespace

Intrinsics make_intrinsics(int width, int height, double fov_y_deg) {
  Intrinsics k;
  k.width = width;
  k.height = height;
  k.fy = 0.5 * height / std::tan(0.5 * fov_y_deg * kPi / 180);
  k.fx = k.fy;
  k.cx = 0.5 * width;
  k.cy = 0.5 * height;
  return k;
}

Pose look_from(Vec3 eye, Vec3 target, Vec3 up) {
  const Vec3 f = normalize(target - eye);
  Vec3 right = cross(f, up);
  if (length(right) < 1e-9) right = cross(f, std::fabs(f.x) < 0.9 ? Vec3{1, 0, 0} : Vec3{0, 0, 1});
  right = normalize(right);
  const Vec3 down = cross(f, right);  // right x down = forward
  Pose p;
  const Vec3 rows[3] = {right, down, f};
  for (int i = 0; i < 3; ++i) {
    p.R[3 * i] = rows[i].x;
    p.R[3 * i + 1] = rows[i].y;
    p.R[3 * i + 2] = rows[i].z;
    p.t[i] = -dot(rows[i], eye);
  }
  return p;
}

Camera to_camera(const Pose& pose, const Intrinsics& k) {
  Camera c;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) c.viewmat[4 * i + j] = static_cast<float>(pose.R[3 * i + j]);
    c.viewmat[4 * i + 3] = static_cast<float>(pose.t[i]);
  }
  c.viewmat[15] = 1;
  c.fx = float(k.fx), c.fy = float(k.fy), c.cx = float(k.cx), c.cy = float(k.cy);
  c.width = k.width;
  c.height = k.height;
  return c;
}

std::vector<Pose> make_rig(const Scene& scene, int views, uint64_t seed) {
  switch (scene.rig) {
    case Rig::kObjectSphere: return object_rig(scene, views, seed, scene.fov_y_deg);
    case Rig::kRoomInside: return room_rig(scene, views, seed);
    case Rig::kAerialGrid: return aerial_rig(scene, views, seed);
  }
  return {};
}

void rotation_to_quaternion(const double m[9], double q[4]) {
  // Shepperd's method: pick the largest diagonal term for a well-conditioned square root.
  const double tr = m[0] + m[4] + m[8];
  double w, x, y, z;
  if (tr > 0) {
    const double s = 2 * std::sqrt(tr + 1);
    w = 0.25 * s, x = (m[7] - m[5]) / s, y = (m[2] - m[6]) / s, z = (m[3] - m[1]) / s;
  } else if (m[0] > m[4] && m[0] > m[8]) {
    const double s = 2 * std::sqrt(1 + m[0] - m[4] - m[8]);
    w = (m[7] - m[5]) / s, x = 0.25 * s, y = (m[1] + m[3]) / s, z = (m[2] + m[6]) / s;
  } else if (m[4] > m[8]) {
    const double s = 2 * std::sqrt(1 + m[4] - m[0] - m[8]);
    w = (m[2] - m[6]) / s, x = (m[1] + m[3]) / s, y = 0.25 * s, z = (m[5] + m[7]) / s;
  } else {
    const double s = 2 * std::sqrt(1 + m[8] - m[0] - m[4]);
    w = (m[3] - m[1]) / s, x = (m[2] + m[6]) / s, y = (m[5] + m[7]) / s, z = 0.25 * s;
  }
  const double n = std::sqrt(w * w + x * x + y * y + z * z) * (w < 0 ? -1 : 1);
  q[0] = w / n, q[1] = x / n, q[2] = y / n, q[3] = z / n;
}

void quaternion_to_rotation(const double q[4], double R[9]) {
  const double n = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  const double w = q[0] / n, x = q[1] / n, y = q[2] / n, z = q[3] / n;
  R[0] = 1 - 2 * (y * y + z * z), R[1] = 2 * (x * y - w * z), R[2] = 2 * (x * z + w * y);
  R[3] = 2 * (x * y + w * z), R[4] = 1 - 2 * (x * x + z * z), R[5] = 2 * (y * z - w * x);
  R[6] = 2 * (x * z - w * y), R[7] = 2 * (y * z + w * x), R[8] = 1 - 2 * (x * x + y * y);
}

}  // namespace gss::synth
