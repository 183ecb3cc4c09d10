// The procedural scenes. World up is -Y (the project's convention, matching COLMAP cameras' +Y down), so
// heights are negative y: a building of height h spans y in [-h, 0].
#include <algorithm>
#include <cmath>

#include "gsscale/errors.h"
#include "synth/rng.h"
#include "synth/scene.h"

namespace gss::synth {
namespace {

constexpr double kPi = 3.14159265358979323846;

uint16_t add_material(Scene* s, const Material& m) {
  s->materials.push_back(m);
  return static_cast<uint16_t>(s->materials.size() - 1);
}

Vec3 random_colour(Rng& r, double lo, double hi) { return {r.uniform(lo, hi), r.uniform(lo, hi), r.uniform(lo, hi)}; }

// A few shapes on a turntable, lit by a sun; shiny parts make the views differ (specular).
Scene make_object(uint64_t seed) {
  Rng r(hash_of(seed, 101));
  Scene s;
  s.name = "object";
  const uint16_t table = add_material(&s, {{0.75, 0.72, 0.65}, Texture::kChecker, 0.2, 0.0, 1});
  const uint16_t ball = add_material(&s, {random_colour(r, 0.5, 0.9), Texture::kNoise, 0.08, 0.6, 48});
  const uint16_t cube = add_material(&s, {random_colour(r, 0.3, 0.8), Texture::kStripes, 0.06, 0.15, 16});
  const uint16_t ring = add_material(&s, {{0.85, 0.65, 0.25}, Texture::kNone, 1, 0.8, 96});
  const uint16_t post = add_material(&s, {random_colour(r, 0.2, 0.7), Texture::kBricks, 0.05, 0.05, 8});

  add_cylinder(&s.mesh, {0, 0.08, 0}, {0, -0.08, 0}, 1.2, 96, table);  // top face at y = 0
  const double a0 = r.uniform(0, 2 * kPi);
  auto at = [&](int k, double rad) {
    const double a = a0 + k * 2 * kPi / 4 + r.uniform(-0.2, 0.2);
    return Vec3{rad * std::cos(a), 0, rad * std::sin(a)};
  };
  const double rb = r.uniform(0.25, 0.35);
  const Vec3 pb = at(0, 0.55);
  add_sphere(&s.mesh, {pb.x, -rb, pb.z}, rb, 32, ball);
  const Vec3 pc = at(1, 0.55);
  const double hc = r.uniform(0.18, 0.26);
  add_box(&s.mesh, {pc.x - hc, -2 * hc, pc.z - hc}, {pc.x + hc, 0, pc.z + hc}, cube, false, true);
  const Vec3 pt = at(2, 0.5);
  add_torus(&s.mesh, {pt.x, -0.32, pt.z}, normalize(Vec3{std::cos(a0), 0, std::sin(a0)}), 0.22, 0.08, 48, ring);
  const Vec3 pp = at(3, 0.5);
  add_cylinder(&s.mesh, {pp.x, 0, pp.z}, {0, -r.uniform(0.5, 0.8), 0}, 0.12, 32, post);

  s.light.direction = normalize(Vec3{r.uniform(-0.6, 0.6), -1.0, r.uniform(-0.6, 0.6)});
  s.light.colour = {1.0, 0.97, 0.9};
  s.ambient = {0.28, 0.3, 0.34};
  s.lo = {-1.2, -0.8, -1.2};
  s.hi = {1.2, 0.05, 1.2};
  s.scale = 2.4;
  s.ao_distance = 0.4;
  for (Effect e : {Effect::kDirect, Effect::kShadows, Effect::kAo, Effect::kSpecular, Effect::kTextures, Effect::kSky,
                   Effect::kAa}) {
    s.preset.set(e, true);
  }
  s.preset.aa_samples = 4;
  s.rig = Rig::kObjectSphere;
  s.default_views = 24;
  s.fov_y_deg = 45;
  s.surface_points = 6000;
  return s;
}

// A closed room with furniture and a lamp: no sky is ever visible, so the preset does not declare it;
// bounce light and occlusion are what make interiors look right.
Scene make_room(uint64_t seed) {
  Rng r(hash_of(seed, 202));
  Scene s;
  s.name = "room";
  const uint16_t floor = add_material(&s, {{0.6, 0.45, 0.3}, Texture::kChecker, 0.5, 0.1, 24});
  const uint16_t wall = add_material(&s, {random_colour(r, 0.6, 0.85), Texture::kBricks, 0.25, 0, 1});
  const uint16_t ceiling = add_material(&s, {{0.85, 0.85, 0.85}, Texture::kNone, 1, 0, 1});
  const uint16_t wood = add_material(&s, {{0.45, 0.3, 0.18}, Texture::kStripes, 0.04, 0.2, 16});
  const uint16_t cloth = add_material(&s, {random_colour(r, 0.2, 0.7), Texture::kNoise, 0.1, 0, 1});
  const uint16_t metal = add_material(&s, {{0.7, 0.7, 0.75}, Texture::kNone, 1, 0.7, 64});

  const double w = 3, d = 2.5, h = 3;
  add_box(&s.mesh, {-w, -h, -d}, {w, 0, d}, wall, true);
  // Separate floor and ceiling quads (slightly inside) give them their own materials.
  add_quad(&s.mesh, {-w, -0.001, -d}, {2 * w, 0, 0}, {0, 0, 2 * d}, floor);  // normal -Y (up)
  add_quad(&s.mesh, {-w, -h + 0.001, -d}, {0, 0, 2 * d}, {2 * w, 0, 0}, ceiling);
  // A table with four legs, a sofa, a cabinet, a few objects.
  const double tx = r.uniform(-1, 1), tz = r.uniform(-0.8, 0.8);
  add_box(&s.mesh, {tx - 0.7, -0.78, tz - 0.45}, {tx + 0.7, -0.72, tz + 0.45}, wood);
  for (int k = 0; k < 4; ++k) {
    const double lx = tx + (k & 1 ? 0.62 : -0.62), lz = tz + (k & 2 ? 0.37 : -0.37);
    add_box(&s.mesh, {lx - 0.04, -0.72, lz - 0.04}, {lx + 0.04, 0, lz + 0.04}, wood, false, true);
  }
  add_sphere(&s.mesh, {tx + 0.3, -0.9, tz}, 0.12, 16, metal);
  add_box(&s.mesh, {-w + 0.1, -0.45, -1.2}, {-w + 1.0, 0, 1.2}, cloth, false, true);
  add_box(&s.mesh, {-w + 0.1, -0.9, -1.2}, {-w + 0.3, -0.45, 1.2}, cloth, false, true);
  add_box(&s.mesh, {w - 0.5, -2.0, d - 1.6}, {w - 0.05, 0, d - 0.4}, wood, false, true);
  for (int k = 0; k < 5; ++k) {
    const double bx = r.uniform(-1.5, 2.2), bz = r.uniform(-2.2, -1.4), bs = r.uniform(0.15, 0.35);
    add_box(&s.mesh, {bx - bs, -2 * bs, bz - bs}, {bx + bs, 0, bz + bs}, k % 2 ? cloth : metal, false, true);
  }

  s.light.point = true;
  s.light.position = {r.uniform(-0.8, 0.8), -h + 0.3, r.uniform(-0.6, 0.6)};
  s.light.colour = {5.0, 4.7, 4.2};
  s.ambient = {0.12, 0.12, 0.13};
  s.lo = {-w, -h, -d};
  s.hi = {w, 0, d};
  s.scale = 6;
  s.ao_distance = 0.8;
  for (Effect e : {Effect::kDirect, Effect::kShadows, Effect::kAo, Effect::kIndirect, Effect::kTextures, Effect::kAa,
                   Effect::kNoise, Effect::kExposure}) {
    s.preset.set(e, true);
  }
  s.preset.aa_samples = 2;
  s.rig = Rig::kRoomInside;
  s.default_views = 32;
  s.fov_y_deg = 70;
  s.surface_points = 12000;
  return s;
}

// A city of `blocks` blocks on a near-square grid, each block a 3x3 lot grid of buildings or parks.
Scene make_city(uint64_t seed, int blocks) {
  Rng r(hash_of(seed, 303));
  Scene s;
  s.name = "city-aerial";
  s.blocks = blocks;
  const uint16_t road = add_material(&s, {{0.32, 0.32, 0.34}, Texture::kNoise, 2.0, 0.05, 8});
  const uint16_t park = add_material(&s, {{0.25, 0.45, 0.2}, Texture::kNoise, 1.5, 0, 1});
  std::vector<uint16_t> facades, roofs;
  for (int k = 0; k < 6; ++k) {
    facades.push_back(add_material(&s, {random_colour(r, 0.4, 0.85), Texture::kWindows, 3.0, 0.3, 32}));
    roofs.push_back(add_material(&s, {random_colour(r, 0.3, 0.6), Texture::kChecker, 2.0, 0, 1}));
  }
  const double lot = 20, street = 12, pitch = 3 * lot + street;
  const int cols = static_cast<int>(std::ceil(std::sqrt(double(blocks))));
  const int rows = (blocks + cols - 1) / cols;
  const double ex = cols * pitch, ez = rows * pitch;
  // The ground, split into one quad per block so its triangles stay small enough for good BVH culling.
  for (int bz = 0; bz < rows; ++bz) {
    for (int bx = 0; bx < cols; ++bx) {
      add_quad(&s.mesh, {bx * pitch, 0, bz * pitch}, {pitch, 0, 0}, {0, 0, pitch}, road);  // normal -Y (up)
    }
  }
  double max_h = 0;
  for (int b = 0; b < blocks; ++b) {
    const double ox = (b % cols) * pitch + street / 2, oz = (b / cols) * pitch + street / 2;
    // Towers are taller near the middle of the city.
    const double cx = (b % cols + 0.5) / cols - 0.5, cz = (b / cols + 0.5) / rows - 0.5;
    const double downtown = std::exp(-6 * (cx * cx + cz * cz));
    for (int l = 0; l < 9; ++l) {
      const double lx = ox + (l % 3) * lot, lz = oz + (l / 3) * lot;
      if (r.uniform() < 0.12) {
        add_quad(&s.mesh, {lx + 1, -0.05, lz + 1}, {lot - 2, 0, 0}, {0, 0, lot - 2}, park);
        continue;
      }
      const double fx = r.uniform(0.55, 0.9) * lot, fz = r.uniform(0.55, 0.9) * lot;
      const double px = lx + r.uniform(0, lot - fx), pz = lz + r.uniform(0, lot - fz);
      const double h = r.uniform(6, 18) + downtown * r.uniform(0, 40);
      max_h = std::max(max_h, h);
      const int style = r.below(6);
      add_box(&s.mesh, {px, -h, pz}, {px + fx, 0, pz + fz}, facades[style], false, true);
      // The roof as its own slab so it gets the roof material; sometimes a setback storey on top.
      add_box(&s.mesh, {px + 0.3, -h - 0.4, pz + 0.3}, {px + fx - 0.3, -h, pz + fz - 0.3}, roofs[style], false, true);
      if (r.uniform() < 0.35) {
        const double sx = fx * 0.4, sz = fz * 0.4, sh = r.uniform(2, 6);
        add_box(&s.mesh, {px + fx * 0.3, -h - 0.4 - sh, pz + fz * 0.3}, {px + fx * 0.3 + sx, -h - 0.4, pz + fz * 0.3 + sz},
                facades[(style + 1) % 6], false, true);
      }
    }
  }
  s.light.direction = normalize(Vec3{0.45, -1.0, 0.3});
  s.light.colour = {1.0, 0.96, 0.88};
  s.ambient = {0.3, 0.32, 0.38};
  s.lo = {0, -max_h, 0};
  s.hi = {ex, 0, ez};
  s.scale = pitch;
  s.ao_distance = 8;
  for (Effect e : {Effect::kDirect, Effect::kShadows, Effect::kTextures, Effect::kSky, Effect::kAa, Effect::kExposure}) {
    s.preset.set(e, true);
  }
  s.preset.aa_samples = 2;
  s.rig = Rig::kAerialGrid;
  s.default_views = std::max(12, 8 * blocks);
  s.fov_y_deg = 60;
  s.surface_points = 4000 * static_cast<size_t>(blocks);
  return s;
}

}  // namespace

const std::vector<std::string>& scene_names() {
  static const std::vector<std::string> names = {"object", "room", "city-aerial"};
  return names;
}

Scene make_scene(const std::string& name, uint64_t seed, int blocks) {
  if (name == "object") return make_object(seed);
  if (name == "room") return make_room(seed);
  if (name == "city-aerial") {
    if (blocks < 1) throw InputError("SynthOptions::blocks must be at least 1 (got " + std::to_string(blocks) + ")");
    return make_city(seed, blocks);
  }
  throw InputError("unknown scene '" + name + "' (known: object, room, city-aerial)");
}

}  // namespace gss::synth
