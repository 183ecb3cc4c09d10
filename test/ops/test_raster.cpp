// The raster stage alone (cl/raster_fwd.cl, cl/raster_bwd.cl; lib/render/raster.cpp) against its float64
// reference (test/reference/raster_ref.cpp, whose gradients are checked against central differences in
// test/reference/test_raster_ref.cpp): the same 2D splats, binned on the device, rasterized forward and
// back. test_render.cpp checks the whole pipeline instead.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <vector>

#include "reference/raster_problem.h"
#include "render/bin.h"
#include "render/raster.h"
#include "support/device.h"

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
    const TileBins bins =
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
