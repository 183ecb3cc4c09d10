#include "synth/shading.h"

#include <cmath>
#include <limits>

#include "synth/rng.h"

namespace gss::synth {
namespace {

double fract(double x) { return x - std::floor(x); }

double lattice(int64_t x, int64_t y, int64_t z) {
  return static_cast<double>(hash_of(uint64_t(x), uint64_t(y), uint64_t(z)) >> 11) * (1.0 / 9007199254740992.0);
}

// Trilinear value noise with a smoothstep fade, in [0, 1).
double value_noise(Vec3 p) {
  const double fx = std::floor(p.x), fy = std::floor(p.y), fz = std::floor(p.z);
  const int64_t ix = int64_t(fx), iy = int64_t(fy), iz = int64_t(fz);
  auto fade = [](double t) { return t * t * (3 - 2 * t); };
  const double u = fade(p.x - fx), v = fade(p.y - fy), w = fade(p.z - fz);
  double acc = 0;
  for (int c = 0; c < 8; ++c) {
    const int dx = c & 1, dy = (c >> 1) & 1, dz = (c >> 2) & 1;
    const double wt = (dx ? u : 1 - u) * (dy ? v : 1 - v) * (dz ? w : 1 - w);
    acc += wt * lattice(ix + dx, iy + dy, iz + dz);
  }
  return acc;
}

double fbm(Vec3 p) {
  double sum = 0, amp = 0.5;
  for (int o = 0; o < 3; ++o, amp *= 0.5, p = p * 2.03) sum += amp * value_noise(p);
  return sum / 0.875;
}

}  // namespace

Vec3 textured_albedo(const Material& m, Vec3 p, Vec3 n) {
  const double s = m.texture_scale;
  switch (m.texture) {
    case Texture::kNone: return m.albedo;
    case Texture::kChecker: {
      // Squares in the surface's plane: the coordinate along the normal's largest axis is left out. A solid
      // checker would sum it too, and a face lying on a cell boundary (the table's top at y = 0) would then
      // flip its squares with the hit point's rounding, a different noise in every view.
      const double c[3] = {p.x / s, p.y / s, p.z / s};
      const double an[3] = {std::fabs(n.x), std::fabs(n.y), std::fabs(n.z)};
      const int skip = an[1] >= an[0] && an[1] >= an[2] ? 1 : (an[0] >= an[2] ? 0 : 2);
      int64_t k = 0;
      for (int a = 0; a < 3; ++a)
        if (a != skip) k += int64_t(std::floor(c[a]));
      return m.albedo * ((k & 1) ? 1.0 : 0.6);
    }
    case Texture::kStripes: return m.albedo * (std::sin(6.283185307179586 * (p.x + p.y + p.z) / s) > 0 ? 1.0 : 0.7);
    case Texture::kNoise: return m.albedo * (0.6 + 0.8 * fbm(p * (1 / s)));
    case Texture::kBricks: {
      // Walls run along x or z; the horizontal coordinate is whichever lies in the wall's plane.
      const double u = std::fabs(n.x) > std::fabs(n.z) ? p.z : p.x;
      const double row = std::floor(p.y / s);
      const double along = (u + (int64_t(row) & 1 ? s : 0)) / (2 * s);
      if (fract(p.y / s) < 0.08 || fract(along) < 0.04) return {0.8, 0.78, 0.75};
      return m.albedo * (0.8 + 0.4 * lattice(int64_t(row), int64_t(std::floor(along)), 7));
    }
    case Texture::kWindows: {
      if (std::fabs(n.y) > 0.5) return m.albedo;  // roofs and ledges have no windows
      const double u = std::fabs(n.x) > std::fabs(n.z) ? p.z : p.x;
      const double fy = fract(-p.y / s), fu = fract(u / s);
      if (fy > 0.3 && fy < 0.85 && fu > 0.2 && fu < 0.8) return {0.12, 0.16, 0.24};
      return m.albedo;
    }
  }
  return m.albedo;
}

Vec3 sky_radiance(Vec3 d, const Vec3* sun) {
  const double up = -d.y;  // world up is -Y
  Vec3 c;
  if (up >= 0) {
    const double t = std::sqrt(up);
    c = Vec3{0.85, 0.88, 0.92} * (1 - t) + Vec3{0.3, 0.5, 0.88} * t;
  } else {
    c = Vec3{0.45, 0.42, 0.38};
  }
  if (sun != nullptr && dot(d, *sun) > 0.9995) c = c + Vec3{3.0, 2.9, 2.6};
  return c;
}

LightSample light_at(const Light& light, Vec3 p) {
  if (!light.point) return {light.direction, std::numeric_limits<double>::infinity(), light.colour};
  const Vec3 d = light.position - p;
  const double dist = std::max(length(d), 1e-6);
  return {d * (1 / dist), dist, light.colour * (1 / (dist * dist))};
}

}  // namespace gss::synth
