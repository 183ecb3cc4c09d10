// SH colour kernels (cl/sh.cl) against the float64 reference, degrees 0..3.
#include <catch2/catch.hpp>

#include "reference/project_ref.h"
#include "reference/sh_ref.h"
#include "render/project.h"
#include "render/renderer.h"
#include "render/sh.h"
#include "support/device.h"
#include "support/scenes.h"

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
