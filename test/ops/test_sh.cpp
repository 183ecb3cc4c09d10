// SH colour kernels (cl/sh.cl) against the float64 reference, degrees 0..3.
// The float64 reference is checked first (closed forms, central differences), then the device
// against the reference.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <functional>
#include <random>
#include <vector>

#include "reference/project_ref.h"
#include "reference/sh_ref.h"
#include "render/project.h"
#include "render/renderer.h"
#include "render/sh.h"
#include "support/device.h"
#include "support/finite_diff.h"
#include "support/scenes.h"

// The reference itself: closed forms and central differences.
namespace {

constexpr double kPi = 3.14159265358979323846;

// Basis function k at the unit direction d, read off sh_fwd with a single small coefficient (0.1 keeps
// 0.1 b + 0.5 clear of the clamp at 0 for every basis function up to degree 3).
double basis(int k, const double d[3]) {
  std::vector<double> coeffs(16 * 3, 0.0);
  coeffs[k * 3] = 0.1;
  const std::vector<double> c = gss::ref::sh_fwd(3, 16, coeffs, {d[0], d[1], d[2]});
  return (c[0] - 0.5) / 0.1;
}


}  // namespace

TEST_CASE("sh_ref basis is orthonormal on the sphere", "[reference]") {
  // Midpoint rule in (z = cos theta, phi): exact enough for these low-degree polynomials.
  const int nz = 200, nphi = 200;
  double gram[16][16] = {};
  for (int iz = 0; iz < nz; ++iz) {
    const double z = -1 + (iz + 0.5) * 2.0 / nz;
    const double rho = std::sqrt(1 - z * z);
    for (int ip = 0; ip < nphi; ++ip) {
      const double phi = (ip + 0.5) * 2 * kPi / nphi;
      const double d[3] = {rho * std::cos(phi), rho * std::sin(phi), z};
      double b[16];
      for (int k = 0; k < 16; ++k) b[k] = basis(k, d);
      const double w = (2.0 / nz) * (2 * kPi / nphi);
      for (int a = 0; a < 16; ++a)
        for (int c = 0; c < 16; ++c) gram[a][c] += w * b[a] * b[c];
    }
  }
  double worst = 0;
  for (int a = 0; a < 16; ++a)
    for (int c = 0; c < 16; ++c) worst = std::max(worst, std::abs(gram[a][c] - (a == c ? 1.0 : 0.0)));
  INFO("max |Gram - I| = " << worst);
  CHECK(worst < 1e-3);

  // Sign/ordering conventions of the gsplat basis: b1 = -0.4886 y, b2 = +0.4886 z, b3 = -0.4886 x.
  const double ex[3] = {1, 0, 0}, ey[3] = {0, 1, 0}, ez[3] = {0, 0, 1};
  CHECK(basis(1, ey) == Approx(-0.48860251190292));
  CHECK(basis(2, ez) == Approx(0.48860251190292));
  CHECK(basis(3, ex) == Approx(-0.48860251190292));
  CHECK(basis(0, ex) == Approx(0.2820947917738781));
  CHECK(basis(12, ez) == Approx(1.865881662950577 - 1.119528997770346));
}

TEST_CASE("sh_ref ignores the direction length and coefficients beyond the degree", "[reference]") {
  std::mt19937_64 rng(7);
  std::normal_distribution<double> nd;
  const int n = 10;
  std::vector<double> coeffs(n * 16 * 3), dirs(n * 3);
  for (double& c : coeffs) c = 0.2 * nd(rng);
  for (double& d : dirs) d = nd(rng);
  std::vector<double> scaled = dirs;
  for (double& d : scaled) d *= 7.5;
  for (int deg = 0; deg <= 3; ++deg) {
    const auto a = gss::ref::sh_fwd(deg, 16, coeffs, dirs);
    const auto b = gss::ref::sh_fwd(deg, 16, coeffs, scaled);
    for (size_t i = 0; i < a.size(); ++i) CHECK(a[i] == Approx(b[i]).margin(1e-14));
    // Degree deg with K = (deg+1)^2 storage gives the same colours as the K = 16 layout.
    const int kd = (deg + 1) * (deg + 1);
    std::vector<double> packed(n * kd * 3);
    for (int i = 0; i < n; ++i)
      for (int k = 0; k < kd; ++k)
        for (int ch = 0; ch < 3; ++ch) packed[(i * kd + k) * 3 + ch] = coeffs[(i * 16 + k) * 3 + ch];
    const auto c = gss::ref::sh_fwd(deg, kd, packed, dirs);
    for (size_t i = 0; i < a.size(); ++i) CHECK(a[i] == c[i]);
  }
}

TEST_CASE("sh_bwd matches central differences", "[reference]") {
  for (int deg = 0; deg <= 3; ++deg) {
    std::mt19937_64 rng(100 + deg);
    std::normal_distribution<double> nd;
    std::uniform_real_distribution<double> len(0.5, 3.0);
    const int n = 16, K = 16;
    std::vector<double> coeffs(n * K * 3), dirs(n * 3), cot(n * 3);
    for (int i = 0; i < n; ++i) {
      double d[3] = {nd(rng), nd(rng), nd(rng)};
      const double l = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]), s = len(rng) / l;
      for (int k = 0; k < 3; ++k) dirs[3 * i + k] = d[k] * s;
      for (int k = 0; k < K * 3; ++k) coeffs[i * K * 3 + k] = 0.3 * nd(rng);
      // A quarter of the Gaussians get a very dark DC so the clamp at 0 is active for them.
      const double dc = (i % 4 == 0) ? -5.0 : 0.5 * nd(rng);
      for (int ch = 0; ch < 3; ++ch) coeffs[i * K * 3 + ch] = dc;
      for (int ch = 0; ch < 3; ++ch) cot[3 * i + ch] = nd(rng);
    }
    // Keep every SH sum away from the clamp kink so central differences are valid.
    const auto col = gss::ref::sh_fwd(deg, K, coeffs, dirs);
    size_t clamped = 0;
    for (int i = 0; i < n; ++i)
      for (int ch = 0; ch < 3; ++ch) {
        std::vector<double> c1(coeffs.begin() + i * K * 3, coeffs.begin() + (i + 1) * K * 3);
        c1[ch] += 10.0 / 0.2820947917738781;  // lifts the sum by 10, clear of the clamp
        const double raw = gss::ref::sh_fwd(deg, K, c1, {dirs[3 * i], dirs[3 * i + 1], dirs[3 * i + 2]})[ch] - 10.0;
        REQUIRE(std::abs(raw) > 1e-3);  // SH sum + 0.5, recovered even where clamped
        clamped += col[3 * i + ch] == 0.0;
      }
    CHECK(clamped >= 12);  // the dark quarter (4 Gaussians x 3 channels) at least

    const gss::ref::ShGrads g = gss::ref::sh_bwd(deg, K, coeffs, dirs, cot);
    auto f = [&] {
      const auto c = gss::ref::sh_fwd(deg, K, coeffs, dirs);
      double l = 0;
      for (size_t i = 0; i < c.size(); ++i) l += cot[i] * c[i];
      return l;
    };
    const auto fd_coeffs = gss::test::central_differences(coeffs, f, 1e-6);
    const auto fd_dirs = gss::test::central_differences(dirs, f, 1e-6);
    const double e_c = gss::test::max_error_over_max(g.v_coeffs, fd_coeffs), e_d = gss::test::max_error_over_max(g.v_dirs, fd_dirs);
    INFO("degree " << deg << ": max err / max |grad| coeffs " << e_c << " dirs " << e_d);
    CHECK(e_c < 1e-7);
    if (deg == 0) {
      for (double v : g.v_dirs) CHECK(v == 0.0);
    } else {
      CHECK(e_d < 1e-6);
    }
    // Coefficients beyond the degree get exactly zero gradient.
    const int nb = (deg + 1) * (deg + 1);
    for (int i = 0; i < n; ++i)
      for (int k = nb; k < K; ++k)
        for (int ch = 0; ch < 3; ++ch) CHECK(g.v_coeffs[(i * K + k) * 3 + ch] == 0.0);
  }
}

// The device against the reference.
using namespace gss;

TEST_CASE("sh_fwd and sh_bwd match the float64 reference", "[kernel]") {
  Context& ctx = test::context();
  const Camera cam = test::make_camera(160, 120);
  const GaussianSet gs = test::random_scene(1500, 3, 5, cam);
  const SceneBuffers scene = upload_scene_buffers(ctx, gs);
  const size_t n = gs.size();
  const int K = scene.K();
  const Projection proj = project_fwd(ctx, scene.geometry(), cam);
  const std::vector<int> radii = proj.radii.download<int>(2 * n);

  double campos[3];
  ref::camera_center(test::to_ref(cam), campos);
  std::vector<double> dirs(3 * n);
  for (size_t i = 0; i < n; ++i)
    for (int k = 0; k < 3; ++k) dirs[3 * i + k] = double(gs.means[3 * i + k]) - campos[k];
  const auto coeffs = test::to_double(gs.sh_coeffs);
  const std::vector<float> v_colors = test::random_normal(3 * n, 9);

  for (int degree = 0; degree <= 3; ++degree) {
    DYNAMIC_SECTION("degree " << degree) {
      const Buffer colors = sh_fwd(ctx, scene.means, scene.sh_coeffs, n, K, degree, cam);
      const auto dev = test::to_double(colors.download<float>(3 * n));
      const auto ref_colors = ref::sh_fwd(degree, K, coeffs, dirs);
      CHECK(test::max_rel_error(dev, ref_colors, 1.0) < 1e-5);

      Buffer v_means(ctx, "test", 3 * n * sizeof(float));
      v_means.fill_zero();
      const Buffer bvc = make_buffer(ctx, "test", v_colors);
      const Buffer v_sh = sh_bwd(ctx, scene.means, scene.sh_coeffs, proj.radii, n, K, degree, cam, bvc, v_means);
      std::vector<double> masked_v(3 * n);
      for (size_t i = 0; i < n; ++i)
        for (int c = 0; c < 3; ++c) masked_v[3 * i + c] = radii[2 * i] > 0 ? v_colors[3 * i + c] : 0.0;
      const ref::ShGrads rg = ref::sh_bwd(degree, K, coeffs, dirs, masked_v);
      CHECK(test::rel_error(test::to_double(v_sh.download<float>(3 * n * K)), rg.v_coeffs) < 1e-5);
      if (degree > 0) CHECK(test::rel_error(test::to_double(v_means.download<float>(3 * n)), rg.v_dirs) < 1e-4);
    }
  }
}
