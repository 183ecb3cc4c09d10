// Gaussian scenes on the host and the cameras that look at them: gss::GaussianSet (structure of arrays of
// the free parameters), 3DGS PLY files (gss::read_ply / gss::write_ply), deterministic procedural scenes
// (gss::make_torus_scene / gss::make_random_scene) and camera placement (gss::Camera, gss::look_at,
// gss::scene_bounds, gss::orbit_cameras).
#pragma once
#include "gsscale/camera.h"
#include "gsscale/errors.h"
#include "gsscale/gaussians.h"
#include "gsscale/orbit.h"
#include "gsscale/ply.h"
#include "gsscale/procedural.h"
