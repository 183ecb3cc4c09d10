// The OpenCL pipeline against gsplat 1.5.3's reference outputs in ../shared/data/golden (via
// compute_golden, the same code gsscale-golden runs). Tolerances as the foundation issue sets them:
// forward values 1e-4 relative where valid, radii exact except where ceil_margin < 1e-4, pixels 1e-4 where
// threshold_margin > 1e-4, gradients ||a - b|| / ||b|| <= 1e-3 (main group) and 1e-2 (other groups).
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <vector>

#include "core/npy.h"
#include "devtools/golden.h"
#include "reference/bin_ref.h"
#include "reference/project_ref.h"
#include "reference/raster_ref.h"
#include "reference/render_ref.h"
#include "reference/sh_ref.h"
#include "support/device.h"
#include "support/scenes.h"
#include "support/test_data.h"

// The float64 reference against the golden data.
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

// The OpenCL pipeline against the golden data.
using namespace gss;

namespace {

struct GoldenCase {
  GoldenManifest manifest;
  std::map<std::string, NpyArray> computed;
  nlohmann::json json;
  size_t n = 0, cameras = 0;

  explicit GoldenCase(const std::string& dir) : manifest(read_golden_manifest(dir)) {
    computed = compute_golden(test::context(), manifest);
    std::ifstream in(std::filesystem::path(dir) / "manifest.json");
    in >> json;
    n = manifest.find("means")->shape[0];
    cameras = manifest.find("viewmats")->shape[0];
  }
  std::vector<double> golden(const std::string& name) const {
    return read_npy((std::filesystem::path(manifest.dir) / manifest.find(name)->file).string()).to_double();
  }
  std::vector<double> ours(const std::string& name) const { return computed.at(name).to_double(); }
  bool has(const std::string& name) const { return computed.count(name) > 0; }
};

// valid[c * N + i]: the reference's own visibility (radii > 0).
std::vector<bool> reference_valid(const GoldenCase& gc) {
  const std::vector<double> radii = gc.golden("radii");
  std::vector<bool> valid(radii.size() / 2);
  for (size_t i = 0; i < valid.size(); ++i) valid[i] = radii[2 * i] > 0 && radii[2 * i + 1] > 0;
  return valid;
}

// Per-Gaussian rows [.., C, N, k]: each row compared to 1e-4 of its largest entry, valid rows only.
// floor: the smallest scale a row is measured against (colours near the clamp at 0 are sums of O(1) SH
// terms, so float32 gives them an absolute, not relative, error).
void check_rows(const GoldenCase& gc, const std::string& name, const std::vector<bool>& valid, double floor = 1e-6) {
  if (!gc.has(name)) return;
  const std::vector<double> a = gc.ours(name), b = gc.golden(name);
  REQUIRE(a.size() == b.size());
  const size_t rows_per_block = valid.size();
  const size_t width = a.size() / rows_per_block;  // entries per (camera, Gaussian), times leading blocks
  size_t bad = 0, checked = 0;
  // Leading axes (e.g. the SH degree of colors) repeat the [C, N] block.
  const size_t blocks = name == "colors" && gc.manifest.find(name)->shape.size() == 4 ? gc.manifest.find(name)->shape[0] : 1;
  const size_t row = width / blocks;
  for (size_t blk = 0; blk < blocks; ++blk)
    for (size_t r = 0; r < rows_per_block; ++r) {
      if (!valid[r]) continue;
      const size_t base = (blk * rows_per_block + r) * row;
      double scale = floor;
      for (size_t j = 0; j < row; ++j) scale = std::max(scale, std::abs(b[base + j]));
      for (size_t j = 0; j < row; ++j) {
        ++checked;
        if (!(std::abs(a[base + j] - b[base + j]) <= 1e-4 * scale)) ++bad;
      }
    }
  INFO(name << ": " << bad << " of " << checked << " values outside 1e-4 relative");
  CHECK(checked > 0);
  CHECK(bad == 0);
}

// Gradient groups from the manifest ("groups": [{name, range: [a, b)}]); one main group otherwise.
void check_gradient(const GoldenCase& gc, const std::string& name) {
  if (!gc.has(name)) return;
  const std::vector<double> a = gc.ours(name), b = gc.golden(name);
  REQUIRE(a.size() == b.size());
  for (double v : a) REQUIRE(std::isfinite(v));
  const std::vector<size_t>& shape = gc.manifest.find(name)->shape;
  size_t n_axis = 0;
  while (n_axis < shape.size() && shape[n_axis] != gc.n) ++n_axis;
  REQUIRE(n_axis < shape.size());
  size_t inner = 1;
  for (size_t d = n_axis + 1; d < shape.size(); ++d) inner *= shape[d];
  std::vector<std::tuple<std::string, size_t, size_t>> groups;
  if (gc.json.contains("groups"))
    for (const auto& g : gc.json["groups"])
      groups.emplace_back(g["name"].get<std::string>(), g["range"][0].get<size_t>(), g["range"][1].get<size_t>());
  if (groups.empty()) groups.emplace_back("main", 0, gc.n);
  for (const auto& [group, lo, hi] : groups) {
    std::vector<double> ga, gb;
    for (size_t i = 0; i < a.size(); ++i) {
      const size_t g = (i / inner) % gc.n;
      if (g >= lo && g < hi) ga.push_back(a[i]), gb.push_back(b[i]);
    }
    const double err = test::rel_error(ga, gb), tol = group == "main" ? 1e-3 : 1e-2;
    INFO(name << " group " << group << ": ||a-b||/||b|| = " << err);
    CHECK(err <= tol);
  }
}

void check_radii(const GoldenCase& gc) {
  const std::vector<double> a = gc.ours("radii"), b = gc.golden("radii"), margin = gc.golden("ceil_margin");
  REQUIRE(a.size() == b.size());
  size_t mismatches = 0;
  for (size_t i = 0; i < a.size(); ++i)
    if (a[i] != b[i] && margin[i / 2] >= 1e-4) ++mismatches;
  INFO("radii differing away from a ceil() decision: " << mismatches);
  CHECK(mismatches == 0);
}

}  // namespace

TEST_CASE("garden_projection: projection, SH colours and the VJP match gsplat", "[golden]") {
  GSS_REQUIRE_SHARED(dir, "golden/garden_projection");
  const GoldenCase gc(dir);
  const std::vector<bool> valid = reference_valid(gc);
  check_radii(gc);
  for (const char* name : {"means2d", "depths", "conics"}) check_rows(gc, name, valid);
  check_rows(gc, "colors", valid, 0.1);
  check_rows(gc, "covars3d", std::vector<bool>(gc.n, true));
  CHECK(test::max_rel_error(gc.ours("campos"), gc.golden("campos"), 1.0) < 1e-6);
  {  // tiles per Gaussian: exact except where the radius itself may differ
    const std::vector<double> a = gc.ours("tiles_per_gauss"), b = gc.golden("tiles_per_gauss"),
                              margin = gc.golden("ceil_margin");
    size_t bad = 0;
    for (size_t i = 0; i < a.size(); ++i) bad += a[i] != b[i] && margin[i] >= 1e-4;
    CHECK(bad == 0);
  }
  for (const char* name : {"grad_means", "grad_quats", "grad_log_scales", "grad_sh_coeffs"}) check_gradient(gc, name);
}

TEST_CASE("small_raster: binning, sorting, compositing and every gradient match the reference", "[golden]") {
  GSS_REQUIRE_SHARED(dir, "golden/small_raster");
  const GoldenCase gc(dir);
  const std::vector<bool> valid = reference_valid(gc);
  check_radii(gc);
  for (const char* name : {"means2d", "depths", "conics", "opacities_2d"}) check_rows(gc, name, valid);
  check_rows(gc, "colors", valid, 0.1);
  check_rows(gc, "covars3d", std::vector<bool>(gc.n, true));
  CHECK(gc.ours("flatten_ids") == gc.golden("flatten_ids"));
  CHECK(gc.ours("isect_offsets") == gc.golden("isect_offsets"));
  CHECK(gc.ours("depth_order") == gc.golden("depth_order"));
  CHECK(gc.ours("tiles_per_gauss") == gc.golden("tiles_per_gauss"));
  {  // keys: the tile part exactly, the float32 depth bits within a few ulps of the float64 depth rounded
    const auto a = gc.computed.at("isect_ids").to_int64();
    const auto b = read_npy((std::filesystem::path(dir) / "isect_ids.npy").string()).to_int64();
    REQUIRE(a.size() == b.size());
    for (size_t i = 0; i < a.size(); ++i) {
      CHECK((a[i] >> 32) == (b[i] >> 32));
      CHECK(std::abs((a[i] & 0xffffffff) - (b[i] & 0xffffffff)) <= 4);
    }
  }
  {  // pixels away from a 1/255 or 1e-4 decision
    const std::vector<double> margin = gc.golden("threshold_margin");
    const std::vector<double> render = gc.ours("render"), ref_render = gc.golden("render");
    const std::vector<double> alpha = gc.ours("alpha"), ref_alpha = gc.golden("alpha");
    size_t bad = 0, checked = 0;
    for (size_t p = 0; p < margin.size(); ++p) {
      if (!(margin[p] > 1e-4)) continue;
      ++checked;
      for (int c = 0; c < 3; ++c) bad += !(std::abs(render[3 * p + c] - ref_render[3 * p + c]) <= 1e-4);
      bad += !(std::abs(alpha[p] - ref_alpha[p]) <= 1e-4);
    }
    INFO(bad << " pixel values outside 1e-4 of " << checked << " pixels checked");
    CHECK(checked > margin.size() / 2);
    CHECK(bad == 0);
  }
  for (const char* name : {"grad_means2d", "grad_conics", "grad_colors", "grad_opacities", "grad_means", "grad_quats",
                           "grad_log_scales", "grad_opacity_logits", "grad_sh_coeffs"})
    check_gradient(gc, name);
}

TEST_CASE("a golden set asking for an array gsscale cannot compute is refused", "[golden]") {
  GSS_REQUIRE_SHARED(dir, "golden/small_raster");
  const std::filesystem::path tmp = std::filesystem::temp_directory_path() / "gss_golden_unknown";
  std::filesystem::remove_all(tmp);
  std::filesystem::create_directories(tmp);
  nlohmann::json j;
  std::ifstream(std::filesystem::path(dir) / "manifest.json") >> j;
  j["arrays"].push_back({{"name", "mystery"}, {"file", "mystery.npy"}, {"dtype", "float64"}, {"shape", {3}},
                         {"role", "output"}});
  std::ofstream(tmp / "manifest.json") << j.dump();
  CHECK_THROWS_WITH(read_golden_manifest(tmp.string()), Catch::Contains("mystery"));
  std::filesystem::remove_all(tmp);
}
