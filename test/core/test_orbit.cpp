#include <catch2/catch.hpp>

#include <cmath>
#include <cstring>
#include <vector>

#include "gsscale/errors.h"
#include "gsscale/orbit.h"
#include "gsscale/procedural.h"

namespace {

// World point to pixel; returns camera-space depth.
double project(const gss::Camera& c, const double p[3], double* u, double* v) {
  double x[3];
  for (int i = 0; i < 3; ++i) {
    x[i] = c.viewmat[i * 4 + 0] * p[0] + c.viewmat[i * 4 + 1] * p[1] + c.viewmat[i * 4 + 2] * p[2] +
           c.viewmat[i * 4 + 3];
  }
  *u = c.fx * x[0] / x[2] + c.cx;
  *v = c.fy * x[1] / x[2] + c.cy;
  return x[2];
}

// Camera centre in world coordinates: -R^T t.
void eye_of(const gss::Camera& c, double eye[3]) {
  for (int j = 0; j < 3; ++j) {
    eye[j] = 0;
    for (int i = 0; i < 3; ++i) eye[j] -= c.viewmat[i * 4 + j] * c.viewmat[i * 4 + 3];
  }
}

}  // namespace

TEST_CASE("orbit: scene_bounds ignores outliers", "[unit]") {
  gss::GaussianSet g = gss::make_torus_scene(2000, 0, 5);
  g.means[0] = 1000.0f;   // x outlier
  g.means[4] = -500.0f;   // y outlier
  const gss::Bounds b = gss::scene_bounds(g);
  CHECK(b.hi[0] < 1.4f);
  CHECK(b.hi[0] > 1.2f);
  CHECK(b.lo[1] > -0.4f);
  CHECK(b.lo[1] < -0.3f);
  CHECK(b.lo[2] < -1.2f);
}

TEST_CASE("orbit: look_at with up = -Y and forward = +Z is the identity pose", "[unit]") {
  const float eye[3] = {0, 0, 0}, target[3] = {0, 0, 5}, up[3] = {0, -1, 0};
  const gss::Camera c = gss::look_at(eye, target, up, 640, 480, 60);
  for (int i = 0; i < 4; ++i) {
    for (int j = 0; j < 4; ++j) CHECK(c.viewmat[i * 4 + j] == Approx(i == j ? 1.0 : 0.0).margin(1e-7));
  }
  CHECK(c.fy == Approx(240.0 / std::tan(M_PI / 6)));
  CHECK(c.fx == c.fy);
  CHECK(c.cx == 320.0f);
  CHECK(c.cy == 240.0f);
  // Looking straight down the up axis still gives a valid rotation.
  const float below[3] = {0, 3, 0};
  const gss::Camera d = gss::look_at(below, eye, up, 64, 64, 60);
  double u, v;
  const double o[3] = {0, 0, 0};
  CHECK(project(d, o, &u, &v) == Approx(3.0));
  CHECK(u == Approx(32.0));
  CHECK(v == Approx(32.0));
}

TEST_CASE("orbit: cameras look at the centre from equal distances with the scene in view", "[unit]") {
  const gss::Bounds b{{-1.0f, -0.5f, 2.0f}, {3.0f, 0.5f, 4.0f}};
  const int W = 800, H = 450;
  const auto cams = gss::orbit_cameras(b, 12, W, H, 50.0f, 25.0f);
  REQUIRE(cams.size() == 12);
  const double centre[3] = {1.0, 0.0, 3.0};
  double first_dist = -1;
  for (size_t k = 0; k < cams.size(); ++k) {
    INFO("camera " << k);
    const gss::Camera& c = cams[k];
    CHECK(c.width == W);
    CHECK(c.height == H);
    // Rotation rows orthonormal and right-handed.
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) {
        double d = 0;
        for (int a = 0; a < 3; ++a) d += c.viewmat[i * 4 + a] * c.viewmat[j * 4 + a];
        CHECK(d == Approx(i == j ? 1.0 : 0.0).margin(1e-6));
      }
    }
    const float* R = c.viewmat.data();
    const double det = R[0] * (R[5] * R[10] - R[6] * R[9]) - R[1] * (R[4] * R[10] - R[6] * R[8]) +
                       R[2] * (R[4] * R[9] - R[5] * R[8]);
    CHECK(det == Approx(1.0).margin(1e-5));
    CHECK(c.viewmat[12] == 0.0f);
    CHECK(c.viewmat[15] == 1.0f);

    double u, v;
    const double depth = project(c, centre, &u, &v);
    CHECK(u == Approx(W / 2.0).margin(1e-2));
    CHECK(v == Approx(H / 2.0).margin(1e-2));
    CHECK(depth > 0);

    double eye[3];
    eye_of(c, eye);
    const double dist = std::sqrt((eye[0] - 1) * (eye[0] - 1) + eye[1] * eye[1] + (eye[2] - 3) * (eye[2] - 3));
    if (first_dist < 0) first_dist = dist;
    CHECK(dist == Approx(first_dist).epsilon(1e-5));
    CHECK(eye[1] < 0);  // positive elevation is toward -Y, the up direction

    // Every corner of the box projects inside the image.
    for (int corner = 0; corner < 8; ++corner) {
      const double p[3] = {corner & 1 ? b.hi[0] : b.lo[0], corner & 2 ? b.hi[1] : b.lo[1],
                           corner & 4 ? b.hi[2] : b.lo[2]};
      CHECK(project(c, p, &u, &v) > 0);
      CHECK(u >= 0);
      CHECK(u <= W);
      CHECK(v >= 0);
      CHECK(v <= H);
    }
  }
  // Azimuths are evenly spaced: neighbouring eyes are all the same distance apart.
  double e0[3], e1[3], e2[3];
  eye_of(cams[0], e0);
  eye_of(cams[1], e1);
  eye_of(cams[2], e2);
  const double d01 = std::hypot(e1[0] - e0[0], e1[2] - e0[2]);
  const double d12 = std::hypot(e2[0] - e1[0], e2[2] - e1[2]);
  CHECK(d01 == Approx(d12).epsilon(1e-5));
}

TEST_CASE("orbit: an orbit from a capture's cameras keeps their centre, axis, distance, elevation and FOV", "[unit]") {
  // A capture circling +Z around (1, 2, 3) at elevation 35 degrees, 50 degree FOV, 12 cameras.
  const gss::Bounds box{{0.f, 1.f, 2.f}, {2.f, 3.f, 4.f}};
  const std::vector<gss::Camera> capture = gss::orbit_cameras(box, 12, 200, 150, 50, 35, {0.f, 0.f, 1.f});
  double ref_eye[3];
  eye_of(capture[0], ref_eye);
  const double ref_dist = std::sqrt(std::pow(ref_eye[0] - 1, 2) + std::pow(ref_eye[1] - 2, 2) + std::pow(ref_eye[2] - 3, 2));
  const std::vector<gss::Camera> ring = gss::orbit_from_cameras(capture, 7, 320, 240);
  REQUIRE(ring.size() == 7);
  const double centre[3] = {1, 2, 3};
  for (size_t i = 0; i < ring.size(); ++i) {
    INFO("camera " << i);
    double eye[3], u, v;
    eye_of(ring[i], eye);
    const double d[3] = {eye[0] - 1, eye[1] - 2, eye[2] - 3};
    const double dist = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    CHECK(dist == Approx(ref_dist).epsilon(1e-5));
    CHECK(std::asin(d[2] / dist) * 180 / 3.14159265358979 == Approx(35).margin(1e-3));
    CHECK(project(ring[i], centre, &u, &v) > 0);  // looks at the centre
    CHECK(u == Approx(160).margin(1e-2));
    CHECK(v == Approx(120).margin(1e-2));
    CHECK(2 * std::atan(0.5 * 240 / ring[i].fy) * 180 / 3.14159265358979 == Approx(50).margin(1e-3));
    // Image up is the capture's +Z: a point above the centre projects higher in the image.
    const double above[3] = {1, 2, 3.5};
    project(ring[i], above, &u, &v);
    CHECK(v < 120);
  }
  double eye0[3];
  eye_of(ring[0], eye0);
  for (int a = 0; a < 3; ++a) CHECK(eye0[a] == Approx(ref_eye[a]).margin(1e-4));  // starts at capture camera 0
  CHECK_THROWS_AS(gss::orbit_from_cameras({capture[0]}, 4, 64, 48), gss::Error);
}

TEST_CASE("procedural: scenes are deterministic and well-formed", "[unit]") {
  for (int degree = 0; degree <= 3; ++degree) {
    const gss::GaussianSet a = gss::make_torus_scene(500, degree, 42);
    const gss::GaussianSet b = gss::make_torus_scene(500, degree, 42);
    const gss::GaussianSet c = gss::make_torus_scene(500, degree, 43);
    REQUIRE(a.size() == 500);
    REQUIRE(a.sh_coeffs.size() == 500u * 3u * (degree + 1) * (degree + 1));
    CHECK(std::memcmp(a.means.data(), b.means.data(), a.means.size() * 4) == 0);
    CHECK(std::memcmp(a.sh_coeffs.data(), b.sh_coeffs.data(), a.sh_coeffs.size() * 4) == 0);
    CHECK(std::memcmp(a.means.data(), c.means.data(), a.means.size() * 4) != 0);
    for (size_t i = 0; i < a.size(); ++i) {
      const float* m = &a.means[i * 3];
      const double ring = std::hypot(m[0], m[2]) - 1.0;
      CHECK(std::hypot(ring, m[1]) <= 0.35 + 1e-5);
      const float* q = &a.quats[i * 4];
      const double qn = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
      CHECK(qn > 0.85);
      CHECK(qn < 1.15);
      for (int k = 0; k < 3; ++k) {
        CHECK(a.log_scales[i * 3 + k] >= std::log(0.02f) - 1e-6);
        CHECK(a.log_scales[i * 3 + k] <= std::log(0.05f) + 1e-6);
        // DC decodes to a colour in [0, 1].
        const double rgb = 0.5 + 0.28209479177387814 * a.sh_coeffs[i * 3 * (degree + 1) * (degree + 1) + k];
        CHECK(rgb >= 0.0);
        CHECK(rgb <= 1.0);
      }
      CHECK(a.opacity_logits[i] >= 1.0f);
      CHECK(a.opacity_logits[i] <= 3.0f);
    }
  }
  const gss::GaussianSet r = gss::make_random_scene(1000, 3, 1);
  REQUIRE(r.size() == 1000);
  for (float x : r.means) {
    CHECK(x >= -1.0f);
    CHECK(x <= 1.0f);
  }
  CHECK_THROWS_AS(gss::make_torus_scene(1, 4, 0), gss::InputError);
}
