// A procedural scene: its mesh and materials, its light, the effects it declares, and the defaults of its
// capture (views, field of view, how many surface points the model gets).
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "synth/effects.h"
#include "synth/mesh.h"
#include "synth/vec.h"

namespace gss::synth {

enum class Texture { kNone, kChecker, kBricks, kNoise, kStripes, kWindows };

struct Material {
  Vec3 albedo{0.7, 0.7, 0.7};
  Texture texture = Texture::kNone;
  double texture_scale = 1;  // world units per texture cell
  double specular = 0;       // Blinn-Phong weight (0: matte)
  double shininess = 32;
};

struct Light {
  bool point = false;     // point light at `position`, else sun along `direction`
  Vec3 direction;         // unit, from the surface toward the sun
  Vec3 position;
  Vec3 colour{1, 1, 1};   // radiance scale (point lights: at distance 1, falling off with 1/d^2)
};

enum class Rig { kObjectSphere, kRoomInside, kAerialGrid };

struct Scene {
  std::string name;
  Mesh mesh;
  std::vector<Material> materials;
  Light light;
  Vec3 ambient{0.25, 0.25, 0.28};   // light from everywhere (scaled by ambient occlusion)
  Vec3 background{0.5, 0.5, 0.5};   // what misses show without the sky effect
  Vec3 lo, hi;                      // bounds of the interesting part (cameras frame it)
  double scale = 1;                 // a typical size: offsets, AO reach and noise are relative to it
  double ao_distance = 0.3;
  EffectSet preset;
  Rig rig = Rig::kObjectSphere;
  int default_views = 24;
  double fov_y_deg = 50;
  size_t surface_points = 6000;     // points sampled on the surface before the visibility filter
  int blocks = 0;                   // city-aerial only
};

// The scene names the generator knows, in the order --help lists them.
const std::vector<std::string>& scene_names();

// Builds a scene deterministically from the seed. `blocks` scales city-aerial (ignored elsewhere).
// Throws gss::InputError for an unknown name.
Scene make_scene(const std::string& name, uint64_t seed, int blocks);

}  // namespace gss::synth
