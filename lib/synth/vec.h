// Small double-precision 3-vectors for scene building, cameras and shading (Embree gets floats).
#pragma once
#include <cmath>

namespace gss::synth {

struct Vec3 {
  double x = 0, y = 0, z = 0;
};

inline Vec3 operator+(Vec3 a, Vec3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline Vec3 operator-(Vec3 a, Vec3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline Vec3 operator*(Vec3 a, double s) { return {a.x * s, a.y * s, a.z * s}; }
inline Vec3 operator*(double s, Vec3 a) { return a * s; }
inline Vec3 mul(Vec3 a, Vec3 b) { return {a.x * b.x, a.y * b.y, a.z * b.z}; }
inline double dot(Vec3 a, Vec3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline Vec3 cross(Vec3 a, Vec3 b) { return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x}; }
inline double length(Vec3 a) { return std::sqrt(dot(a, a)); }
inline Vec3 normalize(Vec3 a) {
  const double n = length(a);
  return n > 0 ? a * (1.0 / n) : Vec3{0, 0, 0};
}

// An orthonormal basis around a unit normal (for sampling the hemisphere), Frisvad/Duff style.
inline void basis(Vec3 n, Vec3* t, Vec3* b) {
  const double s = n.z >= 0 ? 1.0 : -1.0;
  const double a = -1.0 / (s + n.z);
  const double c = n.x * n.y * a;
  *t = {1.0 + s * n.x * n.x * a, s * c, -s * n.x};
  *b = {c, s + n.y * n.y * a, -n.y};
}

}  // namespace gss::synth
