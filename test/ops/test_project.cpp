// Projection kernels (cl/project.cl) against the float64 reference.
#include <catch2/catch.hpp>
#include <cmath>

#include "reference/project_ref.h"
#include "render/renderer.h"
#include "support/device.h"
#include "support/scenes.h"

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

}  // namespace

TEST_CASE("project_fwd matches the float64 reference", "[kernel]") {
  Context& ctx = test::context();
  const Camera cam = test::make_camera(320, 200);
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
  const Camera cam = test::make_camera(320, 200);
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
