// Geometry hard cases against the float64 reference: near-singular 2D covariances (needles, discs seen
// edge-on) and a scene whose world coordinates sit 1e5 away from the origin. Tolerances: docs/numerics.md.
#include <catch2/catch.hpp>
#include <algorithm>
#include <cmath>

#include "ops/test_stability_support.h"
#include "support/device.h"

using namespace gss;

namespace {

// Row-major rotation of the unit quaternion (w, x, y, z), in double.
std::array<double, 9> rotation(double w, double x, double y, double z) {
  const double n = std::sqrt(w * w + x * x + y * y + z * z);
  w /= n, x /= n, y /= n, z /= n;
  return {1 - 2 * (y * y + z * z), 2 * (x * y - w * z),     2 * (x * z + w * y),
          2 * (x * y + w * z),     1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
          2 * (x * z - w * y),     2 * (y * z + w * x),     1 - 2 * (x * x + y * y)};
}

// A rotated camera with centre `centre` (world), 60 degree vertical fov.
Camera rotated_camera(int width, int height, const std::array<double, 9>& R, const std::array<double, 3>& centre) {
  Camera c = test::make_camera(width, height);
  for (int i = 0; i < 3; ++i) {
    double t = 0;
    for (int j = 0; j < 3; ++j) {
      c.viewmat[4 * i + j] = float(R[3 * i + j]);
      t -= R[3 * i + j] * centre[j];
    }
    c.viewmat[4 * i + 3] = float(t);
  }
  return c;
}

// Camera-space point p of a camera (R, centre) in world coordinates: R^T p + centre, in double.
std::array<double, 3> to_world(const std::array<double, 9>& R, const std::array<double, 3>& centre, const double p[3]) {
  std::array<double, 3> w;
  for (int j = 0; j < 3; ++j) w[j] = R[j] * p[0] + R[3 + j] * p[1] + R[6 + j] * p[2] + centre[j];
  return w;
}

// Scene of `random_scene` (which builds it for an identity-rotation camera), moved into the frame of the
// camera (R, centre): the same camera-space picture. Means computed in double, rounded to float once.
GaussianSet moved_scene(const GaussianSet& g0, const Camera& cam0, const std::array<double, 9>& R,
                        const std::array<double, 3>& centre) {
  GaussianSet g = g0;
  for (size_t i = 0; i < g.size(); ++i) {
    double p[3];
    for (int k = 0; k < 3; ++k) p[k] = double(g0.means[3 * i + k]) + double(cam0.viewmat[4 * k + 3]);
    const auto w = to_world(R, centre, p);
    for (int k = 0; k < 3; ++k) g.means[3 * i + k] = float(w[k]);
  }
  return g;
}

struct Errors {
  double render = 0, grad = 0;  // max abs on the image; worst ||a - b|| / ||b|| over the gradient tensors
};

Errors compare(const test::RenderRun& a, const test::RenderRun& b) {
  Errors e;
  e.render = test::max_abs_diff(a.render, b.render);
  for (int t = 0; t < 5; ++t) e.grad = std::max(e.grad, test::rel_error(*a.grads()[t], *b.grads()[t]));
  return e;
}

}  // namespace

TEST_CASE("scene coordinates offset by 1e5 render and differentiate like the centred scene", "[kernel][stability]") {
  Context& ctx = test::context();
  const Camera cam0 = test::make_camera(64, 48);
  const GaussianSet g0 = test::random_scene(300, 1, 31, cam0, -3.f, -2.f);
  const std::array<double, 9> R = rotation(0.9, 0.2, -0.3, 0.25);
  const std::array<double, 3> c_near = {0.3, -0.2, 0.1}, c_far = {1e5 + 0.3, 1e5 - 0.2, 1e5 + 0.1};
  const Camera cam_near = rotated_camera(64, 48, R, c_near), cam_far = rotated_camera(64, 48, R, c_far);
  const GaussianSet near = moved_scene(g0, cam0, R, c_near), far = moved_scene(g0, cam0, R, c_far);
  const std::vector<float> cot = test::random_normal(3 * 64 * 48, 32);

  const test::RenderRun dev_near = test::run_device(ctx, near, cam_near, cot);
  const test::RenderRun dev_far = test::run_device(ctx, far, cam_far, cot);
  const test::RenderRun ref_near = test::run_reference(near, cam_near, cot);
  const test::RenderRun ref_far = test::run_reference(far, cam_far, cot);
  for (const auto* r : {&dev_far.render, &dev_far.v_means, &dev_far.v_quats, &dev_far.v_log_scales, &dev_far.v_sh})
    CHECK(std::all_of(r->begin(), r->end(), [](double v) { return std::isfinite(v); }));

  const Errors kernel_near = compare(dev_near, ref_near), kernel_far = compare(dev_far, ref_far);
  const Errors inputs = compare(ref_far, ref_near), total = compare(dev_far, dev_near);
  INFO("device vs float64, centred: render " << kernel_near.render << ", grads " << kernel_near.grad);
  INFO("device vs float64, offset 1e5 (same float inputs): render " << kernel_far.render << ", grads "
                                                                     << kernel_far.grad);
  INFO("float64 of the offset float inputs vs the centred scene: render " << inputs.render << ", grads "
                                                                           << inputs.grad);
  INFO("device offset vs device centred: render " << total.render << ", grads " << total.grad);
  CHECK(kernel_near.render < 1e-5);
  CHECK(kernel_near.grad < 1e-5);
  // The kernels add little to what float32 inputs at 1e5 already carry (measured 2.4e-4 / 8.3e-4; a plain
  // float R x + t gave 0.042 / 0.053, as large as the input rounding itself).
  CHECK(kernel_far.render < 1e-3);
  CHECK(kernel_far.grad < 5e-3);
  // Against the centred scene the difference is the input rounding (|x| 1e5: 2^-8 = 0.004 per coordinate,
  // 4-20% of these Gaussians' sizes), measured 0.042 / 0.054 in float64 itself.
  CHECK(total.render < inputs.render + 2e-3);
  CHECK(total.grad < inputs.grad + 1e-2);
  CHECK(inputs.render < 0.1);
}

namespace {

// (w, x, y, z) of a rotation by `angle` about the unit axis.
std::array<double, 4> axis_angle(double ax, double ay, double az, double angle) {
  const double s = std::sin(0.5 * angle);
  return {std::cos(0.5 * angle), ax * s, ay * s, az * s};
}

std::array<double, 4> quat_mul(const std::array<double, 4>& a, const std::array<double, 4>& b) {
  return {a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3], a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
          a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1], a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]};
}

}  // namespace

TEST_CASE("discs seen edge-on and needles (2D covariance det -> 0) match float64", "[kernel][stability]") {
  Context& ctx = test::context();
  const Camera cam = test::make_camera(64, 48);
  GaussianSet g;
  g.sh_degree = 0;
  const int n = 12;
  g.resize(n);
  for (int i = 0; i < n; ++i) {
    const double z = 2.5 + 0.25 * i, image_angle = 0.35 * i;
    std::array<double, 4> q;
    double s[3];
    if (i % 3 != 2) {
      // A disc (third axis 1e-8) turned edge-on: its normal (local z) is rotated onto the image's y axis,
      // then the line it makes is turned by image_angle in the image plane. Its 2D covariance before the
      // eps2d dilation is rank one, det 0 up to rounding, with b^2 ~ a c for lines off the pixel axes.
      q = quat_mul(axis_angle(0, 0, 1, image_angle), axis_angle(1, 0, 0, M_PI / 2));
      s[0] = s[1] = i % 3 == 0 ? 0.3 : 30.0;
      s[2] = 1e-8;
    } else {
      // A needle along the view ray: a point in the image, only the dilation keeps det above 0.
      q = {1, 0, 0, 0};
      s[0] = s[1] = 1e-8;
      s[2] = 0.5;
    }
    const double u = 8.0 + 48.0 * (i % 4) / 3.0, v = 10.0 + 28.0 * (i / 4) / 2.0;
    g.means[3 * i] = float((u - cam.cx) / cam.fx * z - cam.viewmat[3]);
    g.means[3 * i + 1] = float((v - cam.cy) / cam.fy * z - cam.viewmat[7]);
    g.means[3 * i + 2] = float(z - cam.viewmat[11]);
    for (int k = 0; k < 4; ++k) g.quats[4 * i + k] = float(q[k]);
    for (int k = 0; k < 3; ++k) g.log_scales[3 * i + k] = float(std::log(s[k]));
    g.opacity_logits[i] = 1.f;
    for (int c = 0; c < 3; ++c) g.sh_coeffs[3 * i + c] = 0.3f * float((i + c) % 4) - 0.4f;
  }
  const std::vector<float> cot = test::random_normal(3 * 64 * 48, 41);
  const test::RenderRun dev = test::run_device(ctx, g, cam, cot), ref = test::run_reference(g, cam, cot);
  for (int i = 0; i < n; ++i) CHECK(dev.radii[2 * i] > 0);  // every one is visible
  // The eps2d dilation (0.3 px^2) keeps det >= 0.09 and the conic bounded; measured: render 1.1e-7, gradients
  // <= 2.3e-6 relative (the same as ordinary scenes), so the 2D covariance is not ill-conditioned here.
  CHECK(test::max_abs_diff(dev.render, ref.render) < 1e-5);
  for (int t = 0; t < 5; ++t) {
    INFO(test::kGradNames[t]);
    CHECK(std::all_of(dev.grads()[t]->begin(), dev.grads()[t]->end(), [](double v) { return std::isfinite(v); }));
    CHECK(test::rel_error(*dev.grads()[t], *ref.grads()[t]) < 2e-5);
  }
}
