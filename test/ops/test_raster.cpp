// The raster stage (cl/raster_fwd.cl, cl/raster_bwd.cl; lib/render/raster.cpp) and its float64 reference
// (test/reference/raster_ref.cpp): the reference against closed forms and central differences (and the
// whole render's reference end to end), then the device stage alone against it on the same 2D splats.
// test_render.cpp checks the device's whole pipeline.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <functional>
#include <random>
#include <vector>

#include "reference/bin_ref.h"
#include "reference/raster_problem.h"
#include "reference/raster_ref.h"
#include "reference/render_ref.h"
#include "render/bin.h"
#include "render/raster.h"
#include "support/device.h"

// The reference itself: closed forms and central differences.
namespace {

using gss::ref::Splats2D;
using gss::ref::TileBins;
using gss::ref::RasterProblem;
using gss::ref::make_raster_problem;
using gss::ref::add_splat;

const double kBg[3] = {0.1, 0.2, 0.3};

double dot_diff(const std::vector<double>& cot, const std::vector<double>& a, const std::vector<double>& base) {
  double l = 0;
  for (size_t i = 0; i < a.size(); ++i) l += cot[i] * (a[i] - base[i]);  // unaffected pixels add exact zeros
  return l;
}

// Central differences of f over x; a component is skipped (and counted) when `stable` says a discrete
// decision (skip, early stop, culling) differs at x +- h, since the function is not differentiable there.
std::vector<double> fd(std::vector<double>& x, const std::function<double()>& f,
                       const std::function<bool()>& stable, double h, size_t& skipped, std::vector<bool>& used) {
  std::vector<double> g(x.size(), 0.0);
  used.assign(x.size(), true);
  for (size_t i = 0; i < x.size(); ++i) {
    const double x0 = x[i];
    x[i] = x0 + h;
    const double fp = f();
    const bool sp = stable();
    x[i] = x0 - h;
    const double fm = f();
    const bool sm = stable();
    x[i] = x0;
    if (!sp || !sm) {
      used[i] = false;
      ++skipped;
      continue;
    }
    g[i] = (fp - fm) / (2 * h);
  }
  return g;
}

// Max |a - b| over the components used, relative to max |b|.
double max_err(const std::vector<double>& a, const std::vector<double>& b, const std::vector<bool>& used) {
  double m = 0, s = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    if (!used[i]) continue;
    m = std::max(m, std::abs(a[i] - b[i]));
    s = std::max(s, std::abs(b[i]));
  }
  return m / std::max(s, 1e-300);
}

}  // namespace

TEST_CASE("raster_ref closed-form pixels", "[reference]") {
  // One pixel (centre (0.5, 0.5)), splats centred on it: sigma = 0.
  Splats2D s;
  std::vector<int> radii;
  std::vector<double> depths;
  const double red[3] = {1, 0, 0}, green[3] = {0, 1, 0}, blue[3] = {0, 0, 1};
  add_splat(s, radii, depths, 0.5, 0.5, 1, 1, 0, 0.6, red, 2.0);
  add_splat(s, radii, depths, 0.5, 0.5, 1, 1, 0, 0.5, green, 1.0);  // in front
  TileBins bins = gss::ref::bin_ref(s.means2d, radii, depths, 1, 1);
  REQUIRE(bins.flatten_ids == std::vector<int>{1, 0});
  auto img = gss::ref::raster_fwd(s, bins, 1, 1, kBg);
  const double t_final = 0.5 * 0.4;
  CHECK(img.render[0] == Approx(0.6 * 0.5 + t_final * kBg[0]));
  CHECK(img.render[1] == Approx(0.5 + t_final * kBg[1]));
  CHECK(img.render[2] == Approx(t_final * kBg[2]));
  CHECK(img.alpha[0] == Approx(1 - t_final));
  CHECK(img.n_contrib[0] == 2);

  // alpha < 1/255 is skipped; 0.999 is the cap; the Gaussian that would bring T to <= 1e-4 is dropped.
  Splats2D s2;
  radii.clear();
  depths.clear();
  add_splat(s2, radii, depths, 0.5, 0.5, 1, 1, 0, 0.0039, blue, 0.5);  // 0.0039 < 1/255: skipped
  add_splat(s2, radii, depths, 0.5, 0.5, 1, 1, 0, 1.0, red, 1.0);      // alpha capped at 0.999
  add_splat(s2, radii, depths, 0.5, 0.5, 1, 1, 0, 0.95, green, 2.0);   // T would be 5e-5: dropped
  add_splat(s2, radii, depths, 0.5, 0.5, 1, 1, 0, 0.01, blue, 3.0);    // behind the stop: never reached
  bins = gss::ref::bin_ref(s2.means2d, radii, depths, 1, 1);
  img = gss::ref::raster_fwd(s2, bins, 1, 1, kBg);
  CHECK(img.n_contrib[0] == 1);
  CHECK(img.render[0] == Approx(0.999 + 0.001 * kBg[0]));
  CHECK(img.render[2] == Approx(0.001 * kBg[2]));
  CHECK(img.alpha[0] == Approx(0.999));
  // The capped alpha passes no gradient to its opacity or shape; its colour still gets alpha * T.
  const auto g = gss::ref::raster_bwd(s2, bins, 1, 1, kBg, {1, 1, 1}, {1});
  CHECK(g.v_opacities[1] == 0.0);
  CHECK(g.v_colors[3] == Approx(0.999));
  CHECK(g.v_opacities[2] == 0.0);
  CHECK(g.v_colors[6] == 0.0);
  CHECK(g.v_opacities[0] == 0.0);
}

TEST_CASE("raster_bwd matches central differences", "[reference]") {
  for (uint64_t seed : {11u, 12u}) {
    RasterProblem p = make_raster_problem(seed);
    const size_t n = p.splats.opacities.size();
    const auto base = gss::ref::raster_fwd(p.splats, p.bins, p.w, p.h, kBg);

    // The problem must exercise early stopping and the 0.999 cap (the test's own count of qualifying pairs).
    size_t early_stops = 0;
    for (int py = 0; py < p.h; ++py)
      for (int px = 0; px < p.w; ++px) {
        const int tile = (py / 16) * p.bins.tiles_x + px / 16;
        int qualifying = 0;
        for (int k = p.bins.tile_offsets[tile]; k < p.bins.tile_offsets[tile + 1]; ++k) {
          const int g = p.bins.flatten_ids[k];
          const double dx = p.splats.means2d[2 * g] - (px + 0.5), dy = p.splats.means2d[2 * g + 1] - (py + 0.5);
          const double* c = &p.splats.conics[3 * g];
          const double sigma = 0.5 * (c[0] * dx * dx + c[2] * dy * dy) + c[1] * dx * dy;
          qualifying += sigma >= 0 && std::min(0.999, p.splats.opacities[g] * std::exp(-sigma)) >= 1.0 / 255;
        }
        early_stops += base.n_contrib[py * p.w + px] < qualifying;
      }
    CHECK(early_stops >= 5);

    const auto g = gss::ref::raster_bwd(p.splats, p.bins, p.w, p.h, kBg, p.v_render, p.v_alpha);
    CHECK(g.v_opacities[n - 1] != 0.0);  // the capped splat still has uncapped pixels around its centre

    auto f = [&] {
      const auto img = gss::ref::raster_fwd(p.splats, p.bins, p.w, p.h, kBg);
      return dot_diff(p.v_render, img.render, base.render) + dot_diff(p.v_alpha, img.alpha, base.alpha);
    };
    auto stable = [&] { return gss::ref::raster_fwd(p.splats, p.bins, p.w, p.h, kBg).n_contrib == base.n_contrib; };
    size_t skipped = 0;
    std::vector<bool> u_m, u_c, u_col, u_o;
    const auto fd_m = fd(p.splats.means2d, f, stable, 1e-6, skipped, u_m);
    const auto fd_c = fd(p.splats.conics, f, stable, 1e-7, skipped, u_c);
    const auto fd_col = fd(p.splats.colors, f, stable, 1e-6, skipped, u_col);
    const auto fd_o = fd(p.splats.opacities, f, stable, 1e-6, skipped, u_o);
    const double e_m = max_err(g.v_means2d, fd_m, u_m), e_c = max_err(g.v_conics, fd_c, u_c);
    const double e_col = max_err(g.v_colors, fd_col, u_col), e_o = max_err(g.v_opacities, fd_o, u_o);
    INFO("seed " << seed << " early stops " << early_stops << " skipped " << skipped << " of " << 9 * n
                 << " | max err / max |grad|: means2d " << e_m << " conics " << e_c << " colors " << e_col
                 << " opacities " << e_o);
    CHECK(skipped <= 9 * n / 50);  // at most 2% of the components sit on a decision
    CHECK(e_m < 1e-6);
    CHECK(e_c < 1e-6);
    CHECK(e_col < 1e-6);
    CHECK(e_o < 1e-6);
  }
}

namespace {

// A small scene in front of a camera with a random pose.
struct SceneProblem {
  gss::ref::Scene scene;
  gss::ref::Camera cam;
  std::vector<double> v_render, v_alpha;
};

SceneProblem make_scene(uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  std::normal_distribution<double> nd;
  SceneProblem p;
  double q[4] = {nd(rng), nd(rng), nd(rng), nd(rng)};
  const double ql = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  for (double& v : q) v /= ql;
  const double w = q[0], x = q[1], y = q[2], z = q[3];
  const double r[9] = {1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
                       2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
                       2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)};
  const double t[3] = {nd(rng), nd(rng), nd(rng)};
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) p.cam.viewmat[4 * i + j] = r[3 * i + j];
    p.cam.viewmat[4 * i + 3] = t[i];
    p.cam.viewmat[12 + i] = 0;
  }
  p.cam.viewmat[15] = 1;
  p.cam.width = 48;
  p.cam.height = 40;
  p.cam.fx = 50;
  p.cam.fy = 52;
  p.cam.cx = 23.7;
  p.cam.cy = 20.4;

  gss::ref::Scene& s = p.scene;
  s.K = 16;
  s.sh_degree = 3;
  const int n = 20;
  for (int i = 0; i < n; ++i) {
    const double zc = 2 + 2 * u(rng);
    const double xc[3] = {(-0.35 + 0.7 * u(rng)) * zc, (-0.3 + 0.6 * u(rng)) * zc, zc};
    for (int k = 0; k < 3; ++k)  // x_w = R^T (x_c - t)
      s.means.push_back(r[k] * (xc[0] - t[0]) + r[3 + k] * (xc[1] - t[1]) + r[6 + k] * (xc[2] - t[2]));
    for (int k = 0; k < 4; ++k) s.quats.push_back(nd(rng));
    for (int k = 0; k < 3; ++k) s.log_scales.push_back(std::log(0.05 + 0.1 * u(rng)));
    s.opacity_logits.push_back(0.5 + nd(rng));
    for (int k = 0; k < 16; ++k)
      for (int ch = 0; ch < 3; ++ch) s.sh_coeffs.push_back(k == 0 ? -1 + 2 * u(rng) : 0.1 * nd(rng));
  }
  for (int k = 0; k < p.cam.width * p.cam.height * 3; ++k) p.v_render.push_back(nd(rng));
  for (int k = 0; k < p.cam.width * p.cam.height; ++k) p.v_alpha.push_back(nd(rng));
  return p;
}

}  // namespace

TEST_CASE("render_bwd matches central differences end to end", "[reference]") {
  SceneProblem p = make_scene(21);
  gss::ref::Scene& s = p.scene;
  const size_t n = s.means.size() / 3;
  const auto base = gss::ref::render_fwd(s, p.cam, kBg);
  size_t visible = 0;
  for (size_t i = 0; i < n; ++i) visible += base.projection.radii[2 * i] > 0;
  REQUIRE(visible == n);
  for (double c : base.splats.colors) REQUIRE(c > 1e-3);  // away from the colour clamp kink

  const auto g = gss::ref::render_bwd(s, p.cam, kBg, {}, p.v_render, p.v_alpha);
  auto f = [&] {
    const auto r = gss::ref::render_fwd(s, p.cam, kBg);
    return dot_diff(p.v_render, r.image.render, base.image.render) +
           dot_diff(p.v_alpha, r.image.alpha, base.image.alpha);
  };
  auto stable = [&] { return gss::ref::render_fwd(s, p.cam, kBg).image.n_contrib == base.image.n_contrib; };
  size_t skipped = 0;
  std::vector<bool> u_m, u_q, u_s, u_o, u_sh;
  const double h = 1e-6;
  const auto fd_m = fd(s.means, f, stable, h, skipped, u_m);
  const auto fd_q = fd(s.quats, f, stable, h, skipped, u_q);
  const auto fd_s = fd(s.log_scales, f, stable, h, skipped, u_s);
  const auto fd_o = fd(s.opacity_logits, f, stable, h, skipped, u_o);
  const auto fd_sh = fd(s.sh_coeffs, f, stable, h, skipped, u_sh);
  const double e_m = max_err(g.v_means, fd_m, u_m), e_q = max_err(g.v_quats, fd_q, u_q);
  const double e_s = max_err(g.v_log_scales, fd_s, u_s), e_o = max_err(g.v_opacity_logits, fd_o, u_o);
  const double e_sh = max_err(g.v_sh_coeffs, fd_sh, u_sh);
  INFO("skipped " << skipped << " of " << 59 * n << " | max err / max |grad|: means " << e_m << " quats " << e_q
                  << " log_scales " << e_s << " opacity_logits " << e_o << " sh " << e_sh);
  CHECK(skipped <= 59 * n / 50);
  CHECK(e_m < 1e-6);
  CHECK(e_q < 1e-6);
  CHECK(e_s < 1e-6);
  CHECK(e_o < 1e-6);
  CHECK(e_sh < 1e-6);
}

// The device against the reference.
using namespace gss;

namespace {

std::vector<float> to_float(const std::vector<double>& v) { return std::vector<float>(v.begin(), v.end()); }

// Max |device - reference| relative to max |reference| (1 where the reference is all zero and the device not).
double rel_err(const std::vector<float>& device, const std::vector<double>& ref) {
  double e = 0, s = 0;
  for (size_t i = 0; i < ref.size(); ++i) {
    e = std::max(e, std::abs(double(device[i]) - ref[i]));
    s = std::max(s, std::abs(ref[i]));
  }
  return s > 0 ? e / s : (e > 0 ? 1.0 : 0.0);
}

}  // namespace

TEST_CASE("raster stage: forward and backward of 2D splats match the float64 reference", "[kernel]") {
  Context& ctx = test::context();
  const std::array<float, 3> bg = {0.1f, 0.2f, 0.3f};
  const double bg_ref[3] = {0.1, 0.2, 0.3};
  for (const uint64_t seed : {11u, 12u, 13u}) {
    INFO("seed " << seed);
    const ref::RasterProblem p = ref::make_raster_problem(seed);
    const uint32_t n = uint32_t(p.splats.opacities.size());
    const size_t pixels = size_t(p.w) * p.h;
    const Buffer means2d = make_buffer(ctx, "test", to_float(p.splats.means2d));
    const Buffer conics = make_buffer(ctx, "test", to_float(p.splats.conics));
    const Buffer colors = make_buffer(ctx, "test", to_float(p.splats.colors));
    const Buffer opacities = make_buffer(ctx, "test", to_float(p.splats.opacities));
    const Buffer radii = make_buffer(ctx, "test", p.radii);
    const Buffer depths = make_buffer(ctx, "test", to_float(p.depths));
    // The reference bins by the whole radius box; the alpha-reach culling only drops pairs that composite
    // nothing (test_render.cpp), so the radius box compares like for like.
    const gss::TileBins bins =
        bin_gaussians(ctx, BinInputs{&means2d, &radii, &depths, &conics, &opacities, n}, p.w, p.h, TileCulling::radius_box);
    REQUIRE(bins.n_isects == p.bins.isect_ids.size());
    const Splats splats{n, &means2d, &conics, &colors, &opacities};

    const RasterImage image = raster_fwd(ctx, splats, bins, p.w, p.h, bg);
    const ref::RasterImage ref_image = ref::raster_fwd(p.splats, p.bins, p.w, p.h, bg_ref);
    const std::vector<float> render = image.render.download<float>(3 * pixels);
    const std::vector<float> alphas = image.alphas.download<float>(pixels);
    double render_err = 0, alpha_err = 0;
    for (size_t i = 0; i < 3 * pixels; ++i) render_err = std::max(render_err, std::abs(render[i] - ref_image.render[i]));
    for (size_t i = 0; i < pixels; ++i) alpha_err = std::max(alpha_err, std::abs(alphas[i] - ref_image.alpha[i]));
    // Measured: 3e-7 (render), 6e-7 (alpha); float32 against float64 over a few dozen splats a pixel.
    CHECK(render_err < 5e-6);
    CHECK(alpha_err < 5e-6);

    const Buffer v_render = make_buffer(ctx, "test", to_float(p.v_render));
    const Buffer v_alpha = make_buffer(ctx, "test", to_float(p.v_alpha));
    const RasterGrads grads = raster_bwd(ctx, splats, bins, image, bg, v_render, &v_alpha);
    const ref::RasterGrads ref_grads = ref::raster_bwd(p.splats, p.bins, p.w, p.h, bg_ref, p.v_render, p.v_alpha);
    const double e_m = rel_err(grads.v_means2d.download<float>(2 * n), ref_grads.v_means2d);
    const double e_c = rel_err(grads.v_conics.download<float>(3 * n), ref_grads.v_conics);
    const double e_col = rel_err(grads.v_colors.download<float>(3 * n), ref_grads.v_colors);
    const double e_o = rel_err(grads.v_opacities.download<float>(n), ref_grads.v_opacities);
    INFO("render " << render_err << " alpha " << alpha_err << " | max err / max |grad|: means2d " << e_m << " conics "
                   << e_c << " colors " << e_col << " opacities " << e_o);
    CHECK(e_m < 2e-5);  // measured at most 1.4e-6 (means2d), 4e-7 (the others)
    CHECK(e_c < 2e-5);
    CHECK(e_col < 2e-5);
    CHECK(e_o < 2e-5);
  }
}
