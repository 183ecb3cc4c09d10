// Deterministic synthetic scenes for demos, tests and benchmarks. Same (count, sh_degree, seed) gives the
// same bits on every platform: only std::mt19937 (whose output the standard fixes) plus explicit arithmetic.
#pragma once
#include <cstddef>
#include <cstdint>

#include "gsscale/gaussians.h"
#include "gsscale/export.h"

namespace gss {

// A torus around the +Y axis through the origin (major radius 1, minor 0.35), Gaussians near the tube
// surface, a colour wheel around the ring and small random higher-order SH so view dependence shows.
// Throws gss::InputError if sh_degree is outside 0..3.
GSS_API GaussianSet make_torus_scene(size_t count, int sh_degree, uint32_t seed);

// Gaussians uniform in the cube [-1, 1]^3 with random colours; the benchmark scene.
GSS_API GaussianSet make_random_scene(size_t count, int sh_degree, uint32_t seed);

}  // namespace gss
