// Projection kernels (cl/project.cl) against the float64 reference.
// The float64 reference is checked first (closed forms, central differences), then the device
// against the reference.
#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstring>
#include <functional>
#include <random>
#include <vector>

#include "reference/project_ref.h"
#include "render/renderer.h"
#include "support/device.h"
#include "support/finite_diff.h"
#include "support/scenes.h"
#include "support/scoped_env.h"

// The reference itself: closed forms and central differences.
namespace {

using gss::ref::Camera;

// Rotation matrix of a unit quaternion (w, x, y, z); the test's own copy of the formula.
void rotation(const double q[4], double r[9]) {
  const double w = q[0], x = q[1], y = q[2], z = q[3];
  const double m[9] = {1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
                       2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
                       2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)};
  std::copy(m, m + 9, r);
}

// A camera with a random pose: world points are generated in camera space and mapped back with to_world.
struct TestCamera {
  Camera cam;
  double r[9], t[3];
  void to_world(const double xc[3], double* out) const {  // x_w = R^T (x_c - t)
    for (int i = 0; i < 3; ++i) out[i] = r[i] * (xc[0] - t[0]) + r[3 + i] * (xc[1] - t[1]) + r[6 + i] * (xc[2] - t[2]);
  }
};

TestCamera make_camera(std::mt19937_64& rng, int w, int h) {
  std::normal_distribution<double> nd;
  double q[4] = {nd(rng), nd(rng), nd(rng), nd(rng)};
  const double len = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  for (double& v : q) v /= len;
  TestCamera tc;
  rotation(q, tc.r);
  for (double& v : tc.t) v = nd(rng);
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) tc.cam.viewmat[4 * i + j] = tc.r[3 * i + j];
    tc.cam.viewmat[4 * i + 3] = tc.t[i];
  }
  for (int j = 0; j < 3; ++j) tc.cam.viewmat[12 + j] = 0;
  tc.cam.viewmat[15] = 1;
  tc.cam.fx = 60.0;
  tc.cam.fy = 58.0;
  tc.cam.cx = 0.47 * w;
  tc.cam.cy = 0.52 * h;
  tc.cam.width = w;
  tc.cam.height = h;
  return tc;
}

struct Problem {
  TestCamera tc;
  std::vector<double> means, quats, log_scales;
  std::vector<double> cot_m2d, cot_con, cot_dep;
};

void add_gaussian(Problem& p, std::mt19937_64& rng, double ux, double uy, double z, double log_scale_lo,
                  double log_scale_hi) {
  std::normal_distribution<double> nd;
  std::uniform_real_distribution<double> ls(log_scale_lo, log_scale_hi);
  const double xc[3] = {ux * z, uy * z, z};
  double xw[3];
  p.tc.to_world(xc, xw);
  p.means.insert(p.means.end(), xw, xw + 3);
  for (int k = 0; k < 4; ++k) p.quats.push_back(nd(rng));
  for (int k = 0; k < 3; ++k) p.log_scales.push_back(ls(rng));
  for (int k = 0; k < 2; ++k) p.cot_m2d.push_back(nd(rng));
  for (int k = 0; k < 3; ++k) p.cot_con.push_back(nd(rng) * 100);  // conics are ~1e-2: weigh them up
  p.cot_dep.push_back(nd(rng));
}

// 20 ordinary Gaussians, 4 beyond the Jacobian clamp (x/z and y/z on both sides) but still overlapping the
// image thanks to their size, and 2 culled ones (too near; off screen).
Problem make_problem(uint64_t seed) {
  std::mt19937_64 rng(seed);
  Problem p;
  p.tc = make_camera(rng, 64, 48);
  std::uniform_real_distribution<double> u(-0.4, 0.4), zd(2.0, 5.0);
  for (int i = 0; i < 20; ++i) add_gaussian(p, rng, u(rng), u(rng), zd(rng), std::log(0.02), std::log(0.2));
  // limits here: x/z in [-0.66, 0.70], y/z in [-0.58, 0.53]
  add_gaussian(p, rng, 0.80, 0.1, 3.0, std::log(0.5), std::log(0.6));
  add_gaussian(p, rng, -0.75, -0.1, 3.0, std::log(0.5), std::log(0.6));
  add_gaussian(p, rng, 0.1, 0.62, 3.0, std::log(0.5), std::log(0.6));
  add_gaussian(p, rng, -0.2, -0.68, 3.0, std::log(0.5), std::log(0.6));
  add_gaussian(p, rng, 0.0, 0.0, 0.005, std::log(0.01), std::log(0.02));  // depth <= near
  add_gaussian(p, rng, 3.0, 0.0, 3.0, std::log(0.01), std::log(0.02));    // far outside the image
  return p;
}

double objective(const Problem& p, const std::vector<double>& means, const std::vector<double>& quats,
                 const std::vector<double>& log_scales, const std::vector<int>& mask_radii) {
  const gss::ref::Projection pr = gss::ref::project_fwd(means, quats, log_scales, p.tc.cam);
  double l = 0;
  const size_t n = means.size() / 3;
  for (size_t i = 0; i < n; ++i) {
    if (mask_radii[2 * i] == 0) continue;  // cotangents are zero where culled
    for (int k = 0; k < 2; ++k) l += p.cot_m2d[2 * i + k] * pr.means2d[2 * i + k];
    for (int k = 0; k < 3; ++k) l += p.cot_con[3 * i + k] * pr.conics[3 * i + k];
    l += p.cot_dep[i] * pr.depths[i];
  }
  return l;
}


}  // namespace

TEST_CASE("project_ref closed-form values", "[reference]") {
  Camera cam{};
  for (int k = 0; k < 16; ++k) cam.viewmat[k] = (k % 5 == 0) ? 1.0 : 0.0;  // identity pose
  cam.fx = 100;
  cam.fy = 80;
  cam.cx = 50;
  cam.cy = 40;
  cam.width = 100;
  cam.height = 80;
  // Identity rotation (unnormalized quaternion (2,0,0,0)), scales (0.1, 0.2, 0.3), at (0.5, -0.2, 4).
  const std::vector<double> means = {0.5, -0.2, 4.0}, quats = {2, 0, 0, 0};
  const std::vector<double> log_scales = {std::log(0.1), std::log(0.2), std::log(0.3)};
  const gss::ref::Projection p = gss::ref::project_fwd(means, quats, log_scales, cam);
  const double cov_expect[9] = {0.01, 0, 0, 0, 0.04, 0, 0, 0, 0.09};
  for (int k = 0; k < 9; ++k) CHECK(p.covars3d[k] == Approx(cov_expect[k]).margin(1e-15));
  CHECK(p.means2d[0] == Approx(100 * 0.5 / 4 + 50));
  CHECK(p.means2d[1] == Approx(80 * -0.2 / 4 + 40));
  CHECK(p.depths[0] == 4.0);
  // J = [[fx/z, 0, -fx x/z^2], [0, fy/z, -fy y/z^2]], cov2d = J diag(s^2) J^T + 0.3 I.
  const double j00 = 25, j02 = -100 * 0.5 / 16, j11 = 20, j12 = -80 * -0.2 / 16;
  const double c00 = j00 * j00 * 0.01 + j02 * j02 * 0.09 + 0.3;
  const double c01 = j02 * j12 * 0.09;
  const double c11 = j11 * j11 * 0.04 + j12 * j12 * 0.09 + 0.3;
  const double det = c00 * c11 - c01 * c01;
  CHECK(p.conics[0] == Approx(c11 / det).epsilon(1e-13));
  CHECK(p.conics[1] == Approx(-c01 / det).epsilon(1e-13));
  CHECK(p.conics[2] == Approx(c00 / det).epsilon(1e-13));
  CHECK(p.radii[0] == static_cast<int>(std::ceil(3.33 * std::sqrt(c00))));
  CHECK(p.radii[1] == static_cast<int>(std::ceil(3.33 * std::sqrt(c11))));

  double campos[3];
  gss::ref::camera_center(cam, campos);
  CHECK(campos[0] == 0.0);

  // Culling: box overlap with (0, W) x (0, H) is strict; near/far planes.
  const std::vector<double> ls_small = {std::log(1e-3), std::log(1e-3), std::log(1e-3)};
  auto radii_at = [&](double x, double y, double z) {
    return gss::ref::project_fwd({x, y, z}, quats, ls_small, cam).radii;
  };
  CHECK(radii_at(0, 0, 0.01)[0] == 0);      // depth == near: culled (depth > near required)
  CHECK(radii_at(0, 0, 0.0101)[0] > 0);
  CHECK(radii_at(0, 0, -1)[0] == 0);
  // r = ceil(3.33 sqrt(0.3 + tiny)) = 2 px; mean at u = -2 - 1e-9 ... u + r > 0 fails.
  CHECK(radii_at((-2.0 - 50) * 4 / 100 - 1e-6, 0, 4)[0] == 0);
  CHECK(radii_at((-2.0 - 50) * 4 / 100 + 1e-6, 0, 4)[0] == 2);
  CHECK(radii_at((100 + 2.0 - 50) * 4 / 100 + 1e-6, 0, 4)[0] == 0);
  CHECK(radii_at((100 + 2.0 - 50) * 4 / 100 - 1e-6, 0, 4)[0] == 2);
}

TEST_CASE("project_bwd matches central differences", "[reference]") {
  for (uint64_t seed : {1u, 2u, 3u}) {
    Problem p = make_problem(seed);
    const size_t n = p.means.size() / 3;
    const gss::ref::Projection base = gss::ref::project_fwd(p.means, p.quats, p.log_scales, p.tc.cam);
    size_t culled = 0;
    for (size_t i = 0; i < n; ++i) culled += base.radii[2 * i] == 0;
    REQUIRE(culled == 2);  // the two planted culled Gaussians, and only them
    CHECK(base.radii[2 * (n - 1)] == 0);
    CHECK(base.radii[2 * (n - 2)] == 0);

    // Masked cotangents are what the golden VJP uses; the culled ones must come back exactly zero anyway.
    const gss::ref::ProjectGrads g = gss::ref::project_bwd(p.means, p.quats, p.log_scales, p.tc.cam, {},
                                                           p.cot_m2d, p.cot_con, p.cot_dep);
    for (size_t i = n - 2; i < n; ++i) {
      for (int k = 0; k < 3; ++k) CHECK(g.v_means[3 * i + k] == 0.0);
      for (int k = 0; k < 4; ++k) CHECK(g.v_quats[4 * i + k] == 0.0);
    }

    auto f = [&] { return objective(p, p.means, p.quats, p.log_scales, base.radii); };
    const double h = 1e-6;
    const std::vector<double> fd_means = gss::test::central_differences(p.means, f, h);
    const std::vector<double> fd_quats = gss::test::central_differences(p.quats, f, h);
    const std::vector<double> fd_scales = gss::test::central_differences(p.log_scales, f, h);
    const double e_means = gss::test::max_error_over_max(g.v_means, fd_means);
    const double e_quats = gss::test::max_error_over_max(g.v_quats, fd_quats);
    const double e_scales = gss::test::max_error_over_max(g.v_log_scales, fd_scales);
    INFO("seed " << seed << ": max err / max |grad|: means " << e_means << " quats " << e_quats << " log_scales "
                 << e_scales);
    CHECK(e_means < 1e-6);
    CHECK(e_quats < 1e-6);
    CHECK(e_scales < 1e-6);

    // The clamp is really active for Gaussians 20..23: sliding such a mean along the clamped camera axis
    // (tz fixed) leaves J and so the conic unchanged, while an ordinary Gaussian's conic moves.
    const double* r = p.tc.r;  // row k of R is camera axis k in world coordinates
    struct Slide {
      size_t gauss;
      int axis;       // 0: camera x, 1: camera y
      double step;    // further out beyond the limit
      bool clamped;
    };
    for (const Slide& s : {Slide{0, 0, 0.05, false}, Slide{20, 0, 0.05, true}, Slide{21, 0, -0.05, true},
                           Slide{22, 1, 0.05, true}, Slide{23, 1, -0.05, true}}) {
      std::vector<double> moved = p.means;
      for (int k = 0; k < 3; ++k) moved[3 * s.gauss + k] += s.step * r[3 * s.axis + k];
      const gss::ref::Projection pm = gss::ref::project_fwd(moved, p.quats, p.log_scales, p.tc.cam);
      double dcon = 0;
      for (int k = 0; k < 3; ++k)
        dcon = std::max(dcon, std::abs(pm.conics[3 * s.gauss + k] - base.conics[3 * s.gauss + k]) /
                                  std::abs(base.conics[3 * s.gauss + 2 * (s.axis == 1)]));
      INFO("gaussian " << s.gauss << " conic change " << dcon);
      CHECK((dcon < 1e-12) == s.clamped);
      CHECK(std::abs(pm.means2d[2 * s.gauss + s.axis] - base.means2d[2 * s.gauss + s.axis]) > 0.1);  // unclamped
    }
  }
}

// The device against the reference.
using namespace gss;

namespace {

struct DeviceProjection {
  std::vector<float> means2d, depths, conics, opacities;
  std::vector<int> radii;
};

DeviceProjection download(const Projection& p) {
  return {p.means2d.download<float>(2 * p.n), p.depths.download<float>(p.n), p.conics.download<float>(3 * p.n),
          p.opacities.download<float>(p.n), p.radii.download<int>(2 * p.n)};
}

// A scene for the lane kernels (cl/lanes.cl): 2007 Gaussians (not a multiple of 16, so the last work-item
// has 7 lanes) with every hard case mixed in: zero and tiny quaternions, scales from 1e-8 to 1e4, means at
// and behind the near plane, beyond the Jacobian's clamp on each side, far off screen, and a run of 40
// culled ones in a row (whole work-items of culled lanes).
GaussianSet lane_scene(const gss::Camera& cam) {
  GaussianSet gs = test::random_scene(2007, 0, 21, cam, -5.f, -1.5f);
  for (size_t i = 0; i < gs.size(); ++i) {
    float* m = &gs.means[3 * i];
    float* q = &gs.quats[4 * i];
    float* s = &gs.log_scales[3 * i];
    switch (i % 11) {
      case 1:
        q[0] = q[1] = q[2] = q[3] = 0.f;
        break;
      case 2:
        q[0] = 1e-20f, q[1] = q[2] = q[3] = 0.f;
        break;
      case 3:
        s[0] = std::log(1e-8f);
        break;
      case 4:
        s[1] = std::log(1e4f);
        break;
      case 5:
        m[2] = i % 2 ? 0.f : -1.f;
        break;  // at the camera, behind it
      case 6:
        m[0] = (i % 2 ? 1.f : -1.f) * 1.2f * m[2], s[0] = s[1] = std::log(0.5f);
        break;  // x clamped
      case 7:
        m[1] = (i % 2 ? 1.f : -1.f) * 1.2f * m[2], s[0] = s[1] = std::log(0.5f);
        break;  // y clamped
      default:
        break;
    }
  }
  for (size_t i = 500; i < 540; ++i) gs.means[3 * i] = 1e3f;  // far off screen
  return gs;
}

template <class T>
size_t bit_mismatches(const std::vector<T>& a, const std::vector<T>& b) {
  size_t bad = a.size() == b.size() ? 0 : 1;
  for (size_t i = 0; i < std::min(a.size(), b.size()); ++i) bad += std::memcmp(&a[i], &b[i], sizeof(T)) != 0;
  return bad;
}

}  // namespace

TEST_CASE("project_fwd matches the float64 reference", "[kernel]") {
  Context& ctx = test::context();
  const gss::Camera cam = test::make_camera(320, 200);
  const GaussianSet gs = test::random_scene(3000, 0, 7, cam, -5.f, -1.5f);
  const SceneBuffers scene = upload_scene_buffers(ctx, gs);
  const Projection proj = project_fwd(ctx, scene.geometry(), cam);
  const DeviceProjection d = download(proj);
  const ref::Projection r = ref::project_fwd(test::to_double(gs.means), test::to_double(gs.quats),
                                             test::to_double(gs.log_scales), test::to_ref(cam));
  size_t visible = 0, radius_mismatch = 0;
  for (size_t i = 0; i < gs.size(); ++i) {
    const bool ref_visible = r.radii[2 * i] > 0 || r.radii[2 * i + 1] > 0;
    const bool dev_visible = d.radii[2 * i] > 0 || d.radii[2 * i + 1] > 0;
    // The culling test is the same inequality; only a Gaussian on the image border may flip.
    if (ref_visible != dev_visible) {
      ++radius_mismatch;
      continue;
    }
    if (!ref_visible) continue;
    ++visible;
    for (int k = 0; k < 2; ++k) {
      CHECK(std::abs(d.means2d[2 * i + k] - r.means2d[2 * i + k]) <= 1e-4 * std::max(1.0, std::abs(r.means2d[2 * i + k])));
      // ceil() may round differently only when 3.33 sqrt(cov) is within float error of an integer.
      if (d.radii[2 * i + k] != r.radii[2 * i + k]) ++radius_mismatch;
    }
    CHECK(std::abs(d.depths[i] - r.depths[i]) <= 1e-5 * r.depths[i]);
    for (int k = 0; k < 3; ++k) {
      const double scale = std::max(std::abs(r.conics[3 * i]), std::abs(r.conics[3 * i + 2]));
      CHECK(std::abs(d.conics[3 * i + k] - r.conics[3 * i + k]) <= 1e-4 * scale);
    }
    CHECK(std::abs(d.opacities[i] - 1 / (1 + std::exp(-double(gs.opacity_logits[i])))) < 1e-6);
  }
  CHECK(visible > 1000);
  CHECK(radius_mismatch <= 3);
}

TEST_CASE("project_bwd matches the float64 reference VJP", "[kernel]") {
  Context& ctx = test::context();
  const gss::Camera cam = test::make_camera(320, 200);
  const GaussianSet gs = test::random_scene(2000, 0, 11, cam, -5.f, -1.5f);
  const SceneBuffers scene = upload_scene_buffers(ctx, gs);
  const Projection proj = project_fwd(ctx, scene.geometry(), cam);
  const size_t n = gs.size();
  const std::vector<float> v_means2d = test::random_normal(2 * n, 1), v_conics = test::random_normal(3 * n, 2),
                           v_depths = test::random_normal(n, 3), v_opac = test::random_normal(n, 4);
  const Buffer bm = make_buffer(ctx, "test", v_means2d), bc = make_buffer(ctx, "test", v_conics),
               bd = make_buffer(ctx, "test", v_depths), bo = make_buffer(ctx, "test", v_opac);
  const ProjectGrads g = project_bwd(ctx, scene.geometry(), proj, cam, {}, bm, bc, &bd, &bo);

  const ref::Camera rc = test::to_ref(cam);
  const auto means = test::to_double(gs.means), quats = test::to_double(gs.quats),
             log_scales = test::to_double(gs.log_scales);
  const ref::Projection r = ref::project_fwd(means, quats, log_scales, rc);
  // Cotangents only where both sides agree the Gaussian is visible.
  const std::vector<int> dev_radii = proj.radii.download<int>(2 * n);
  std::vector<double> cm = test::to_double(v_means2d), cc = test::to_double(v_conics), cd = test::to_double(v_depths);
  for (size_t i = 0; i < n; ++i)
    if (r.radii[2 * i] == 0 || dev_radii[2 * i] == 0) {
      cm[2 * i] = cm[2 * i + 1] = 0;
      cc[3 * i] = cc[3 * i + 1] = cc[3 * i + 2] = 0;
      cd[i] = 0;
    }
  const ref::ProjectGrads rg = ref::project_bwd(means, quats, log_scales, rc, {}, cm, cc, cd);
  std::vector<double> dev_vm = test::to_double(g.v_means.download<float>(3 * n)),
                      dev_vq = test::to_double(g.v_quats.download<float>(4 * n)),
                      dev_vs = test::to_double(g.v_log_scales.download<float>(3 * n));
  for (size_t i = 0; i < n; ++i)
    if (r.radii[2 * i] == 0) {
      for (int k = 0; k < 3; ++k) dev_vm[3 * i + k] = dev_vs[3 * i + k] = 0;
      for (int k = 0; k < 4; ++k) dev_vq[4 * i + k] = 0;
    }
  CHECK(test::rel_error(dev_vm, rg.v_means) < 1e-4);
  CHECK(test::rel_error(dev_vq, rg.v_quats) < 1e-4);
  CHECK(test::rel_error(dev_vs, rg.v_log_scales) < 1e-4);
  // v_opacity_logits = v_opacity * o (1 - o)
  const std::vector<float> vl = g.v_opacity_logits.download<float>(n);
  for (size_t i = 0; i < n; ++i) {
    if (dev_radii[2 * i] == 0) {
      CHECK(vl[i] == 0.f);
      continue;
    }
    const double o = 1 / (1 + std::exp(-double(gs.opacity_logits[i])));
    CHECK(std::abs(vl[i] - v_opac[i] * o * (1 - o)) < 1e-6);
  }
}

TEST_CASE(
    "project_fwd and project_bwd on 16 lanes per work-item give the one-lane bits, hard cases and a partial last item",
    "[kernel]") {
  Context& ctx = test::context();
  const gss::Camera cam = test::make_camera(320, 200);
  const GaussianSet gs = lane_scene(cam);
  const SceneBuffers scene = upload_scene_buffers(ctx, gs);
  const size_t n = gs.size();
  const Buffer bm = make_buffer(ctx, "test", test::random_normal(2 * n, 1)),
               bc = make_buffer(ctx, "test", test::random_normal(3 * n, 2)),
               bd = make_buffer(ctx, "test", test::random_normal(n, 3)),
               bo = make_buffer(ctx, "test", test::random_normal(n, 4));
  struct Outputs {
    DeviceProjection fwd;
    std::vector<std::vector<float>> bwd;
  } out[2];
  for (int l = 0; l < 2; ++l) {
    test::ScopedEnv lanes("GSS_KERNEL_LANES", l == 0 ? "1" : "16");
    const Projection proj = project_fwd(ctx, scene.geometry(), cam);
    const ProjectGrads g = project_bwd(ctx, scene.geometry(), proj, cam, {}, bm, bc, &bd, &bo);
    out[l] = {download(proj),
              {g.v_means.download<float>(3 * n), g.v_quats.download<float>(4 * n),
               g.v_log_scales.download<float>(3 * n), g.v_opacity_logits.download<float>(n)}};
  }
  size_t culled = 0;
  for (size_t i = 0; i < n; ++i) culled += out[0].fwd.radii[2 * i] == 0 && out[0].fwd.radii[2 * i + 1] == 0;
  CHECK(culled > 100);  // culled lanes and whole work-items of them are exercised
  CHECK(culled < n / 2);
  CHECK(bit_mismatches(out[0].fwd.means2d, out[1].fwd.means2d) == 0);
  CHECK(bit_mismatches(out[0].fwd.depths, out[1].fwd.depths) == 0);
  CHECK(bit_mismatches(out[0].fwd.conics, out[1].fwd.conics) == 0);
  CHECK(bit_mismatches(out[0].fwd.radii, out[1].fwd.radii) == 0);
  CHECK(bit_mismatches(out[0].fwd.opacities, out[1].fwd.opacities) == 0);
  for (int k = 0; k < 4; ++k) {
    INFO("backward output " << k << " (v_means, v_quats, v_log_scales, v_opacity_logits)");
    CHECK(bit_mismatches(out[0].bwd[k], out[1].bwd[k]) == 0);
  }
}
