// Gaussian scenes on the host and the cameras that look at them: gss::GaussianSet (structure of arrays of
// the free parameters), 3DGS PLY files (gss::read_ply / gss::write_ply), deterministic procedural scenes
// (gss::make_torus_scene / gss::make_random_scene) and camera placement (gss::Camera, gss::look_at,
// gss::scene_bounds, gss::orbit_cameras).
#pragma once
#include "core/camera.h"
#include "core/gaussians.h"
#include "core/orbit.h"
#include "core/ply.h"
#include "core/procedural.h"
#include "gsscale/errors.h"
