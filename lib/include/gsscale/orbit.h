// Scene bounds and camera placement for renders without a dataset (demos, benchmarks, golden images).
//
// Convention: world "up" is -Y by default, matching the camera's +Y-down axis, so an identity viewmat is
// a level camera looking along +Z. Orbits circle the up axis through the bounds' centre; positive
// elevation raises the cameras toward up, looking down at the centre.
#pragma once
#include <array>
#include <vector>

#include "gsscale/camera.h"
#include "gsscale/gaussians.h"
#include "gsscale/export.h"

namespace gss {

struct Bounds {
  float lo[3], hi[3];
};

// Per-axis 1st..99th percentile of the means, so a few stray Gaussians do not blow up the box.
// Throws gss::Error on an empty set.
GSS_API Bounds scene_bounds(const GaussianSet& gaussians);

// A pinhole camera at eye looking at target (COLMAP axes: +X right, +Y down, +Z forward); `up` is the
// world direction that appears toward the top of the image. fx = fy from fov_y, principal point at the
// image centre. Throws gss::Error if eye == target.
GSS_API Camera look_at(const float eye[3], const float target[3], const float up[3], int width, int height,
               float fov_y_deg);

// `count` cameras evenly spaced in azimuth around the bounds' centre, all at the same distance, chosen
// so the bounds' enclosing sphere fits inside both the horizontal and vertical field of view. `up` is the
// scene's up direction (the orbit axis; need not be unit length): the default -Y suits COLMAP-style
// captures, +Z suits Blender-made scenes. Camera 0 sits on the -Z side of the centre, or on the -Y side
// when `up` is (nearly) along Z. Throws gss::Error on a zero `up`.
GSS_API std::vector<Camera> orbit_cameras(const Bounds& bounds, int count, int width, int height, float fov_y_deg = 60,
                                  float elevation_deg = 20, const std::array<float, 3>& up = {0.0f, -1.0f, 0.0f});

// An orbit like the capture's own: `count` cameras around the point nearest all the capture cameras'
// viewing rays (their mean position when the rays are parallel), circling their mean image-up direction
// at their median distance from that point and median elevation, with their median vertical field of
// view. Camera 0 is at the first capture camera's azimuth. So a turntable of a trained model stays where
// the training views were, inside the region they constrain. Throws gss::Error for fewer than two cameras.
GSS_API std::vector<Camera> orbit_from_cameras(const std::vector<Camera>& capture, int count, int width, int height);

}  // namespace gss
