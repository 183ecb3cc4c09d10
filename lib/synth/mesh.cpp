#include "synth/mesh.h"

#include <cmath>

namespace gss::synth {
namespace {

constexpr double kPi = 3.14159265358979323846;

uint32_t push_vertex(Mesh* m, Vec3 p, Vec3 n) {
  const uint32_t id = static_cast<uint32_t>(m->vertex_count());
  m->positions.insert(m->positions.end(), {float(p.x), float(p.y), float(p.z)});
  n = normalize(n);
  m->normals.insert(m->normals.end(), {float(n.x), float(n.y), float(n.z)});
  return id;
}

void push_triangle(Mesh* m, uint32_t a, uint32_t b, uint32_t c, uint16_t material) {
  m->indices.insert(m->indices.end(), {a, b, c});
  m->material.push_back(material);
}

// A (rows+1) x (cols+1) vertex grid from a parametric surface, two triangles per cell; `flip` reverses the
// winding so the geometric normal agrees with the supplied one.
template <typename F>
void add_grid(Mesh* m, int rows, int cols, uint16_t material, F&& surface) {
  const uint32_t base = static_cast<uint32_t>(m->vertex_count());
  for (int i = 0; i <= rows; ++i) {
    for (int j = 0; j <= cols; ++j) {
      Vec3 p, n;
      surface(double(i) / rows, double(j) / cols, &p, &n);
      push_vertex(m, p, n);
    }
  }
  for (int i = 0; i < rows; ++i) {
    for (int j = 0; j < cols; ++j) {
      const uint32_t a = base + i * (cols + 1) + j, b = a + 1, c = a + (cols + 1), d = c + 1;
      push_triangle(m, a, c, b, material);
      push_triangle(m, b, c, d, material);
    }
  }
}

Vec3 any_perpendicular(Vec3 a) {
  Vec3 t, b;
  basis(normalize(a), &t, &b);
  return t;
}

}  // namespace

double Mesh::triangle_area(size_t t) const {
  const Vec3 a = vertex(indices[3 * t]), b = vertex(indices[3 * t + 1]), c = vertex(indices[3 * t + 2]);
  return 0.5 * length(cross(b - a, c - a));
}

void add_quad(Mesh* m, Vec3 corner, Vec3 u, Vec3 v, uint16_t material) {
  const Vec3 n = cross(u, v);
  const uint32_t a = push_vertex(m, corner, n), b = push_vertex(m, corner + u, n);
  const uint32_t c = push_vertex(m, corner + u + v, n), d = push_vertex(m, corner + v, n);
  push_triangle(m, a, b, c, material);
  push_triangle(m, a, c, d, material);
}

void add_box(Mesh* m, Vec3 lo, Vec3 hi, uint16_t material, bool inward, bool skip_bottom) {
  const Vec3 dx{hi.x - lo.x, 0, 0}, dy{0, hi.y - lo.y, 0}, dz{0, 0, hi.z - lo.z};
  // Six faces with outward normals (u x v points out); inward swaps u and v. World up is -Y, so the
  // "bottom" face is the one at hi.y.
  struct Face {
    Vec3 corner, u, v;
    bool bottom;
  };
  const Face faces[6] = {
      {lo, dx, dz, false},       // y = lo.y, normal -Y (top)
      {lo + dy, dz, dx, true},   // y = hi.y, normal +Y (bottom)
      {lo, dz, dy, false},       // x = lo.x, normal -X
      {lo + dx, dy, dz, false},  // x = hi.x, normal +X
      {lo, dy, dx, false},       // z = lo.z, normal -Z
      {lo + dz, dx, dy, false},  // z = hi.z, normal +Z
  };
  for (const Face& f : faces) {
    if (skip_bottom && f.bottom) continue;
    if (inward) {
      add_quad(m, f.corner, f.v, f.u, material);
    } else {
      add_quad(m, f.corner, f.u, f.v, material);
    }
  }
}

void add_sphere(Mesh* m, Vec3 centre, double radius, int rings, uint16_t material) {
  add_grid(m, rings, 2 * rings, material, [&](double s, double t, Vec3* p, Vec3* n) {
    const double theta = s * kPi, phi = t * 2 * kPi;
    *n = {std::sin(theta) * std::cos(phi), -std::cos(theta), std::sin(theta) * std::sin(phi)};
    *p = centre + *n * radius;
  });
}

void add_cylinder(Mesh* m, Vec3 base, Vec3 axis, double radius, int segments, uint16_t material) {
  const Vec3 a = normalize(axis);
  const Vec3 u = any_perpendicular(a), v = cross(a, u);
  add_grid(m, 1, segments, material, [&](double s, double t, Vec3* p, Vec3* n) {
    const double phi = -t * 2 * kPi;
    *n = u * std::cos(phi) + v * std::sin(phi);
    *p = base + axis * s + *n * radius;
  });
  // The cap at the far end (the near end stands on the floor).
  const Vec3 top = base + axis;
  const uint32_t c = push_vertex(m, top, a);
  const uint32_t first = static_cast<uint32_t>(m->vertex_count());
  for (int i = 0; i < segments; ++i) {
    const double phi = -2 * kPi * i / segments;
    push_vertex(m, top + (u * std::cos(phi) + v * std::sin(phi)) * radius, a);
  }
  for (int i = 0; i < segments; ++i) {
    push_triangle(m, c, first + (i + 1) % segments, first + i, material);
  }
}

void add_torus(Mesh* m, Vec3 centre, Vec3 axis, double major, double minor, int segments, uint16_t material) {
  const Vec3 a = normalize(axis);
  const Vec3 u = any_perpendicular(a), v = cross(a, u);
  add_grid(m, segments, segments / 2, material, [&](double s, double t, Vec3* p, Vec3* n) {
    const double phi = -s * 2 * kPi, theta = t * 2 * kPi;
    const Vec3 ring = u * std::cos(phi) + v * std::sin(phi);
    *n = ring * std::cos(theta) + a * std::sin(theta);
    *p = centre + ring * major + *n * minor;
  });
}

}  // namespace gss::synth
