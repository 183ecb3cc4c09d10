// The float64 references against the gsplat 1.5.3 golden sets in ../shared/data/golden.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "core/npy.h"
#include "reference/bin_ref.h"
#include "reference/project_ref.h"
#include "reference/raster_ref.h"
#include "reference/render_ref.h"
#include "reference/sh_ref.h"
#include "support/test_data.h"

namespace {

using gss::ref::Camera;

std::vector<double> load_d(const std::string& dir, const std::string& name) {
  return gss::read_npy(dir + "/" + name + ".npy").to_double();
}

std::vector<int64_t> load_i(const std::string& dir, const std::string& name) {
  return gss::read_npy(dir + "/" + name + ".npy").to_int64();
}

// Slice [offset, offset + len) of a flat array.
std::vector<double> slice(const std::vector<double>& v, size_t offset, size_t len) {
  return std::vector<double>(v.begin() + offset, v.begin() + offset + len);
}

double rel_l2(const std::vector<double>& a, const std::vector<double>& b) {
  REQUIRE(a.size() == b.size());
  double num = 0, den = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    num += (a[i] - b[i]) * (a[i] - b[i]);
    den += b[i] * b[i];
  }
  return den > 0 ? std::sqrt(num / den) : std::sqrt(num);
}

// max |a - b| / (1 + |b|): relative for large values, absolute for small ones.
double max_rel(const std::vector<double>& a, const std::vector<double>& b) {
  REQUIRE(a.size() == b.size());
  double m = 0;
  for (size_t i = 0; i < a.size(); ++i) m = std::max(m, std::abs(a[i] - b[i]) / (1 + std::abs(b[i])));
  return m;
}

Camera camera_from(const std::vector<double>& viewmats, const std::vector<double>& ks, int c, int w, int h) {
  Camera cam;
  for (int k = 0; k < 16; ++k) cam.viewmat[k] = viewmats[16 * c + k];
  cam.fx = ks[9 * c + 0];
  cam.cx = ks[9 * c + 2];
  cam.fy = ks[9 * c + 4];
  cam.cy = ks[9 * c + 5];
  cam.width = w;
  cam.height = h;
  return cam;
}

}  // namespace

TEST_CASE("reference projection, SH and binning match garden_projection", "[reference][golden]") {
  GSS_REQUIRE_SHARED(dir, "golden/garden_projection");
  const auto means = load_d(dir, "means"), quats = load_d(dir, "quats"), log_scales = load_d(dir, "log_scales");
  const auto sh = load_d(dir, "sh_coeffs");
  const auto viewmats = load_d(dir, "viewmats"), ks = load_d(dir, "Ks");
  const auto wh = load_i(dir, "image_wh");
  const int w = static_cast<int>(wh[0]), h = static_cast<int>(wh[1]);
  const size_t n = means.size() / 3;
  const int n_cams = static_cast<int>(viewmats.size() / 16);
  REQUIRE(n == 8000);
  REQUIRE(n_cams == 3);

  const auto g_cov = load_d(dir, "covars3d"), g_campos = load_d(dir, "campos");
  const auto g_radii = load_i(dir, "radii"), g_tiles = load_i(dir, "tiles_per_gauss");
  const auto g_means2d = load_d(dir, "means2d"), g_depths = load_d(dir, "depths"), g_conics = load_d(dir, "conics");
  const auto g_colors = load_d(dir, "colors"), ceil_margin = load_d(dir, "ceil_margin");
  const auto cot_m2d = load_d(dir, "cot_means2d"), cot_con = load_d(dir, "cot_conics");
  const auto cot_dep = load_d(dir, "cot_depths"), cot_col = load_d(dir, "cot_colors");

  std::vector<double> v_means(n * 3, 0.0), v_quats(n * 4, 0.0), v_log_scales(n * 3, 0.0), v_sh(n * 48, 0.0);
  double worst_cov = 0, worst_campos = 0, worst_m2d = 0, worst_depth = 0, worst_conic = 0, worst_color = 0;
  for (int c = 0; c < n_cams; ++c) {
    const Camera cam = camera_from(viewmats, ks, c, w, h);
    const gss::ref::Projection p = gss::ref::project_fwd(means, quats, log_scales, cam);
    if (c == 0) worst_cov = max_rel(p.covars3d, g_cov);

    double campos[3];
    gss::ref::camera_center(cam, campos);
    for (int k = 0; k < 3; ++k) worst_campos = std::max(worst_campos, std::abs(campos[k] - g_campos[3 * c + k]));

    size_t radii_mismatch = 0, fragile_mismatch = 0, valid = 0;
    std::vector<double> m2d_ref, m2d_gold, con_ref, con_gold, dep_ref, dep_gold;
    for (size_t i = 0; i < n; ++i) {
      const size_t ci = c * n + i;
      const bool same = p.radii[2 * i] == g_radii[2 * ci] && p.radii[2 * i + 1] == g_radii[2 * ci + 1];
      if (!same) (ceil_margin[ci] < 1e-4 ? fragile_mismatch : radii_mismatch)++;
      if (g_radii[2 * ci] > 0 && g_radii[2 * ci + 1] > 0) {
        ++valid;
        for (int k = 0; k < 2; ++k) {
          m2d_ref.push_back(p.means2d[2 * i + k]);
          m2d_gold.push_back(g_means2d[2 * ci + k]);
        }
        for (int k = 0; k < 3; ++k) {
          con_ref.push_back(p.conics[3 * i + k]);
          con_gold.push_back(g_conics[3 * ci + k]);
        }
        dep_ref.push_back(p.depths[i]);
        dep_gold.push_back(g_depths[ci]);
      }
    }
    INFO("camera " << c << " valid " << valid << " fragile radii mismatches " << fragile_mismatch);
    CHECK(radii_mismatch == 0);
    CHECK(valid == std::vector<size_t>{5047, 4660, 4051}[c]);
    worst_m2d = std::max(worst_m2d, max_rel(m2d_ref, m2d_gold));
    worst_conic = std::max(worst_conic, max_rel(con_ref, con_gold));
    worst_depth = std::max(worst_depth, max_rel(dep_ref, dep_gold));

    // SH colours, every degree, unmasked (all Gaussians), dirs = mean - campos.
    std::vector<double> dirs(n * 3);
    for (size_t i = 0; i < n; ++i)
      for (int k = 0; k < 3; ++k) dirs[3 * i + k] = means[3 * i + k] - campos[k];
    for (int d = 0; d <= 3; ++d) {
      const auto col = gss::ref::sh_fwd(d, 16, sh, dirs);
      worst_color = std::max(worst_color, max_rel(col, slice(g_colors, (static_cast<size_t>(d) * n_cams + c) * n * 3, n * 3)));
    }

    // Binning: tiles per Gaussian on the 41 x 27 grid.
    const gss::ref::TileBins bins = gss::ref::bin_ref(p.means2d, p.radii, p.depths, w, h);
    CHECK(bins.tiles_x == 41);
    CHECK(bins.tiles_y == 27);
    size_t tile_mismatch = 0;
    for (size_t i = 0; i < n; ++i) tile_mismatch += bins.tiles_per_gauss[i] != g_tiles[c * n + i];
    CHECK(tile_mismatch == 0);

    // The VJP for this camera: projection part plus SH (degree 3) part, accumulated over cameras.
    const gss::ref::ProjectGrads pg = gss::ref::project_bwd(
        means, quats, log_scales, cam, {}, slice(cot_m2d, c * n * 2, n * 2), slice(cot_con, c * n * 3, n * 3),
        slice(cot_dep, c * n, n));
    const gss::ref::ShGrads sg = gss::ref::sh_bwd(3, 16, sh, dirs, slice(cot_col, c * n * 3, n * 3));
    for (size_t i = 0; i < n * 3; ++i) v_means[i] += pg.v_means[i] + sg.v_dirs[i];
    for (size_t i = 0; i < n * 4; ++i) v_quats[i] += pg.v_quats[i];
    for (size_t i = 0; i < n * 3; ++i) v_log_scales[i] += pg.v_log_scales[i];
    for (size_t i = 0; i < n * 48; ++i) v_sh[i] += sg.v_coeffs[i];
  }
  INFO("max rel errors: cov " << worst_cov << " campos(abs) " << worst_campos << " means2d " << worst_m2d
                              << " depths " << worst_depth << " conics " << worst_conic << " colors " << worst_color);
  CHECK(worst_cov < 1e-12);
  CHECK(worst_campos < 1e-12);
  CHECK(worst_m2d < 1e-9);
  CHECK(worst_depth < 1e-9);
  CHECK(worst_conic < 1e-9);
  CHECK(worst_color < 1e-9);

  const double e_means = rel_l2(v_means, load_d(dir, "grad_means"));
  const double e_quats = rel_l2(v_quats, load_d(dir, "grad_quats"));
  const double e_scales = rel_l2(v_log_scales, load_d(dir, "grad_log_scales"));
  const double e_sh = rel_l2(v_sh, load_d(dir, "grad_sh_coeffs"));
  INFO("VJP rel L2: means " << e_means << " quats " << e_quats << " log_scales " << e_scales << " sh " << e_sh);
  CHECK(e_means < 1e-6);
  CHECK(e_quats < 1e-6);
  CHECK(e_scales < 1e-6);
  CHECK(e_sh < 1e-6);
}

TEST_CASE("reference pipeline matches small_raster", "[reference][golden]") {
  GSS_REQUIRE_SHARED(dir, "golden/small_raster");
  gss::ref::Scene scene;
  scene.means = load_d(dir, "means");
  scene.quats = load_d(dir, "quats");
  scene.log_scales = load_d(dir, "log_scales");
  scene.opacity_logits = load_d(dir, "opacity_logits");
  scene.sh_coeffs = load_d(dir, "sh_coeffs");
  scene.K = 16;
  scene.sh_degree = 3;
  const size_t n = scene.means.size() / 3;
  REQUIRE(n == 400);
  const auto wh = load_i(dir, "image_wh");
  const int w = static_cast<int>(wh[0]), h = static_cast<int>(wh[1]);
  const Camera cam = camera_from(load_d(dir, "viewmats"), load_d(dir, "Ks"), 0, w, h);
  const auto bg_v = load_d(dir, "background");
  const double bg[3] = {bg_v[0], bg_v[1], bg_v[2]};

  const gss::ref::Render r = gss::ref::render_fwd(scene, cam, bg);
  const auto g_radii = load_i(dir, "radii");
  for (size_t i = 0; i < 2 * n; ++i) CHECK(r.projection.radii[i] == g_radii[i]);
  CHECK(max_rel(r.splats.means2d, load_d(dir, "means2d")) < 1e-9);
  CHECK(max_rel(r.splats.conics, load_d(dir, "conics")) < 1e-9);
  CHECK(max_rel(r.splats.colors, load_d(dir, "colors")) < 1e-9);
  CHECK(max_rel(r.splats.opacities, load_d(dir, "opacities")) < 1e-12);

  // Binning: exact integers.
  const auto g_isect = load_i(dir, "isect_ids"), g_flat = load_i(dir, "flatten_ids");
  const auto g_off = load_i(dir, "isect_offsets"), g_tiles = load_i(dir, "tiles_per_gauss");
  REQUIRE(r.bins.isect_ids.size() == g_isect.size());
  size_t id_mismatch = 0;
  for (size_t k = 0; k < g_isect.size(); ++k)
    id_mismatch += r.bins.isect_ids[k] != g_isect[k] || r.bins.flatten_ids[k] != g_flat[k];
  CHECK(id_mismatch == 0);
  REQUIRE(r.bins.tile_offsets.size() == g_off.size() + 1);
  for (size_t t = 0; t < g_off.size(); ++t) CHECK(r.bins.tile_offsets[t] == g_off[t]);
  CHECK(r.bins.tile_offsets.back() == static_cast<int>(g_isect.size()));
  for (size_t i = 0; i < n; ++i) CHECK(r.bins.tiles_per_gauss[i] == g_tiles[i]);

  // Image.
  const double e_render = max_rel(r.image.render, load_d(dir, "render"));
  const double e_alpha = max_rel(r.image.alpha, load_d(dir, "alpha"));
  CHECK(e_render < 1e-10);
  CHECK(e_alpha < 1e-10);
  const auto g_nc = load_i(dir, "n_contrib");
  size_t nc_mismatch = 0;
  for (size_t p = 0; p < g_nc.size(); ++p) nc_mismatch += r.image.n_contrib[p] != g_nc[p];
  CHECK(nc_mismatch == 0);

  // 2D gradients with the golden 2D inputs, then end to end.
  const auto cot_render = load_d(dir, "cot_render"), cot_alpha = load_d(dir, "cot_alpha");
  const gss::ref::SceneGrads g = gss::ref::render_bwd(scene, cam, bg, {}, cot_render, cot_alpha);
  const double e_m2d = rel_l2(g.raster.v_means2d, load_d(dir, "grad_means2d"));
  const double e_con = rel_l2(g.raster.v_conics, load_d(dir, "grad_conics"));
  const double e_col = rel_l2(g.raster.v_colors, load_d(dir, "grad_colors"));
  const double e_opa = rel_l2(g.raster.v_opacities, load_d(dir, "grad_opacities"));
  const double e_means = rel_l2(g.v_means, load_d(dir, "grad_means"));
  const double e_quats = rel_l2(g.v_quats, load_d(dir, "grad_quats"));
  const double e_scales = rel_l2(g.v_log_scales, load_d(dir, "grad_log_scales"));
  const double e_logit = rel_l2(g.v_opacity_logits, load_d(dir, "grad_opacity_logits"));
  const double e_sh = rel_l2(g.v_sh_coeffs, load_d(dir, "grad_sh_coeffs"));
  INFO("render " << e_render << " alpha " << e_alpha << " | grads means2d " << e_m2d << " conics " << e_con
                 << " colors " << e_col << " opacities " << e_opa << " means " << e_means << " quats " << e_quats
                 << " log_scales " << e_scales << " logits " << e_logit << " sh " << e_sh);
  CHECK(e_m2d < 1e-6);
  CHECK(e_con < 1e-6);
  CHECK(e_col < 1e-6);
  CHECK(e_opa < 1e-6);
  CHECK(e_means < 1e-6);
  CHECK(e_quats < 1e-6);
  CHECK(e_scales < 1e-6);
  CHECK(e_logit < 1e-6);
  CHECK(e_sh < 1e-6);
}
