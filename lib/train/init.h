// Initial Gaussians and scene measures for training (the gsplat/Inria recipe).
#pragma once
#include <array>
#include <cstdint>
#include <utility>
#include <vector>

#include "gsscale/camera.h"
#include "gsscale/dataset.h"
#include "gsscale/gaussians.h"

namespace gss {

// One Gaussian per SfM point: mean = the point; isotropic log-scale = log of the point's neighbour
// distance d = sqrt(mean of the squared distances to its 3 nearest neighbours), as gsplat and Inria
// compute it (equal to the plain mean distance when the three are equally far), with d clamped to
// >= 1e-7 so duplicate points do not give log(0); identity rotation (1, 0, 0, 0); opacity logit =
// logit(init_opacity); SH DC = (rgb / 255 - 0.5) / C0 (C0 = 0.28209479177387814), higher SH zero.
// Fewer than 4 points use the neighbours there are; a single point gets d = 1. Nearest neighbours come
// from a k-d tree (O(N log N)). Throws gss::InputError for an empty cloud, mismatched sizes or
// non-finite coordinates.
GaussianSet init_from_points(const std::vector<std::array<float, 3>>& xyz,
                             const std::vector<std::array<uint8_t, 3>>& rgb, int sh_degree,
                             float init_opacity = 0.1f);

// Per point, the distance d above (exposed for tests and for the random initialisation).
std::vector<float> neighbour_distances(const std::vector<std::array<float, 3>>& xyz, int k = 3);

// 1.1 x the largest distance of a camera centre from the mean centre (gsplat's scene scale: the
// reference length of the position learning rate and the densification thresholds). Throws
// gss::InputError for an empty list; 1.1 x 0 = 0 for a single camera, so callers clamp if they need.
float scene_scale(const std::vector<Camera>& cameras);

// Camera centre in world coordinates: -R^T t of the world-to-camera viewmat.
std::array<float, 3> camera_centre(const Camera& camera);

// n points uniform in the box [lo, hi] (Inria's random initialisation for captures without SfM points),
// deterministic for a seed on every platform (mt19937_64 bits mapped by hand, not std distributions).
std::vector<std::array<float, 3>> random_points_in_bounds(size_t n, const std::array<float, 3>& lo,
                                                          const std::array<float, 3>& hi, uint64_t seed);

// Inria's start for captures without SfM points: n points from random_points_in_bounds(n, lo, hi, seed)
// with uniform random 8-bit colours from a stream of their own (also fixed by the seed), so the same
// seed gives the same cloud on every platform.
PointCloud random_point_cloud(size_t n, const std::array<float, 3>& lo, const std::array<float, 3>& hi,
                              uint64_t seed);

// The point the cameras look at: the least-squares closest point to their optical axes (the origin for
// NeRF-synthetic's rigs). Near-parallel axes (a forward-facing capture) give a point among the cameras;
// when fewer than half the cameras have it in front, the mean of the camera centres. Throws
// gss::InputError for no cameras.
std::array<float, 3> camera_focus(const std::vector<Camera>& cameras);

// Where random initial points go: the cube (lo, hi) about camera_focus with half-size `extent` times the
// cameras' median distance to it. extent 1/3 is Inria's [-1.3, 1.3]^3 for NeRF-synthetic (cameras 4.03
// from the origin). Inside the rig, so no point starts beside a held-out camera, where no training view
// could ever clear it. Throws gss::InputError when extent is not positive or the distance is 0.
std::pair<std::array<float, 3>, std::array<float, 3>> random_init_box(const std::vector<Camera>& cameras,
                                                                      float extent);

}  // namespace gss
