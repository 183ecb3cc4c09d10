// Test scenes and comparisons shared by the kernel tests: a camera, random Gaussians in its view,
// float -> double conversion for the float64 references, and error norms.
#pragma once
#include <cstdint>
#include <vector>

#include "gsscale/camera.h"
#include "gsscale/gaussians.h"
#include "reference/camera_ref.h"
#include "reference/render_ref.h"

namespace gss::test {

// A camera at the origin looking down +Z (identity rotation) with a slight translation, pinhole.
Camera make_camera(int width, int height, float focal = 0.f /* 0: 60 degree vertical fov */);
ref::Camera to_ref(const Camera& cam);

// n Gaussians in front of the camera, spread over the image, depth in [2, 6], log-scales in
// [log_scale_lo, log_scale_hi], random unnormalized quaternions, opacity logits N(0, 1.5).
GaussianSet random_scene(size_t n, int sh_degree, uint32_t seed, const Camera& cam, float log_scale_lo = -4.f,
                         float log_scale_hi = -2.5f);
ref::Scene to_ref(const GaussianSet& g);

std::vector<double> to_double(const std::vector<float>& v);
std::vector<double> to_double(const std::vector<int>& v);
std::vector<float> random_normal(size_t n, uint32_t seed);
// An RGB image [H, W, 3] of independent uniform values in [0, 1).
std::vector<float> random_image(int width, int height, uint32_t seed);

// ||a - b|| / max(||b||, tiny) over all entries.
double rel_error(const std::vector<double>& a, const std::vector<double>& b);
// max_i |a_i - b_i| / max(|b_i|, floor)
double max_rel_error(const std::vector<double>& a, const std::vector<double>& b, double floor = 1e-6);
bool all_finite(const std::vector<float>& v);

}  // namespace gss::test
