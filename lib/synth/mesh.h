// Triangle meshes for the procedural scenes: positions, per-vertex normals (smooth where the shape is
// curved, per face where it is flat) and one material per triangle.
#pragma once
#include <array>
#include <cstdint>
#include <vector>

#include "synth/vec.h"

namespace gss::synth {

struct Mesh {
  std::vector<float> positions;  // 3 per vertex
  std::vector<float> normals;    // 3 per vertex, unit
  std::vector<uint32_t> indices;  // 3 per triangle
  std::vector<uint16_t> material;  // 1 per triangle

  size_t vertex_count() const { return positions.size() / 3; }
  size_t triangle_count() const { return indices.size() / 3; }
  Vec3 vertex(uint32_t i) const { return {positions[3 * i], positions[3 * i + 1], positions[3 * i + 2]}; }
  Vec3 normal(uint32_t i) const { return {normals[3 * i], normals[3 * i + 1], normals[3 * i + 2]}; }
  double triangle_area(size_t t) const;
};

// Builders append to `mesh`. `inward` flips the faces of closed shapes so their inside is the visible side
// (the room's walls).
void add_quad(Mesh* mesh, Vec3 corner, Vec3 edge_u, Vec3 edge_v, uint16_t material);  // normal = u x v
void add_box(Mesh* mesh, Vec3 lo, Vec3 hi, uint16_t material, bool inward = false, bool skip_bottom = false);
void add_sphere(Mesh* mesh, Vec3 centre, double radius, int rings, uint16_t material);
void add_cylinder(Mesh* mesh, Vec3 base, Vec3 axis, double radius, int segments, uint16_t material);
// Torus around `axis` (unit) through `centre`.
void add_torus(Mesh* mesh, Vec3 centre, Vec3 axis, double major, double minor, int segments, uint16_t material);

}  // namespace gss::synth
