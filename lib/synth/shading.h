// Shading helpers without rays: procedural textures, the sky, the light seen from a point.
#pragma once
#include "synth/scene.h"
#include "synth/vec.h"

namespace gss::synth {

// The albedo of `m` at world point p with shading normal n (solid textures need no UVs).
Vec3 textured_albedo(const Material& m, Vec3 p, Vec3 n);

// Radiance of the sky along unit direction d; `sun` (unit, toward the sun) adds a disc when non-null.
Vec3 sky_radiance(Vec3 d, const Vec3* sun);

struct LightSample {
  Vec3 to_light;   // unit
  double distance; // to the light (infinity for the sun)
  Vec3 radiance;   // arriving at p, before the cosine
};
LightSample light_at(const Light& light, Vec3 p);

}  // namespace gss::synth
