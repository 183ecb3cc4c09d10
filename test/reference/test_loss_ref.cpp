// Checks of the loss reference: finite differences of its gradient, SSIM(x, x) = 1, and closed forms
// for constant images (including the zero-padded border).
#include <catch2/catch.hpp>
#include <cmath>
#include <vector>

#include "reference/loss_ref.h"
#include "support/finite_diff.h"
#include "support/scenes.h"

namespace {

std::vector<double> random_image(int width, int height, unsigned seed) {
  return gss::test::to_double(gss::test::random_image(width, height, seed));
}

// Mass of the normalized 1D sigma-1.5 window that falls inside [0, n) around index i.
double mass_inside(int i, int n) {
  double g[11], sum = 0;
  for (int k = 0; k < 11; ++k) {
    g[k] = std::exp(-double((k - 5) * (k - 5)) / 4.5);
    sum += g[k];
  }
  double m = 0;
  for (int k = 0; k < 11; ++k)
    if (i + k - 5 >= 0 && i + k - 5 < n) m += g[k] / sum;
  return m;
}

}  // namespace

TEST_CASE("loss_ref gradient matches central differences", "[reference]") {
  const int w = 13, h = 9;
  std::vector<double> x = random_image(w, h, 1);
  const std::vector<double> y = random_image(w, h, 2);
  for (double lambda : {0.2, 1.0, 0.0}) {
    // Keep every |x - y| well clear of the L1 kink relative to the step.
    const gss::ref::Loss analytic = gss::ref::image_loss(x, y, w, h, lambda, true);
    const std::vector<double> numeric = gss::test::central_differences(
        x, [&] { return gss::ref::image_loss(x, y, w, h, lambda, false).loss; }, 1e-6);
    INFO("lambda " << lambda);
    CHECK(gss::test::max_error_over_max(analytic.v_render, numeric) < 1e-6);
  }
}

TEST_CASE("loss_ref SSIM of an image with itself is 1 and its loss is 0", "[reference]") {
  const int w = 13, h = 9;
  const std::vector<double> x = random_image(w, h, 3);
  CHECK(gss::ref::ssim(x, x, w, h) == Approx(1.0).epsilon(1e-12));
  const gss::ref::Loss l = gss::ref::image_loss(x, x, w, h);
  CHECK(std::abs(l.loss) < 1e-12);
  // x = y is a maximum of SSIM and the L1 subgradient is taken as 0 there: the gradient vanishes.
  double m = 0;
  for (double g : l.v_render) m = std::max(m, std::abs(g));
  CHECK(m < 1e-12);
}

TEST_CASE("loss_ref matches closed forms on constant images", "[reference]") {
  // With x = a and y = b everywhere, a pixel whose window keeps mass s inside the image has
  // mx = s a, E[x^2] = s a^2, so var x = (s - s^2) a^2, cov = (s - s^2) a b, var y = (s - s^2) b^2.
  const int w = 21, h = 17;
  const double a = 0.7, b = 0.3, c1 = 1e-4, c2 = 9e-4;
  const std::vector<double> x(size_t(w) * h * 3, a), y(size_t(w) * h * 3, b);
  const std::vector<double> map = gss::ref::ssim_map(x, y, w, h);
  double mean = 0;
  for (int i = 0; i < h; ++i)
    for (int j = 0; j < w; ++j) {
      const double s = mass_inside(i, h) * mass_inside(j, w);
      const double v = s - s * s;
      const double expect = (2 * s * s * a * b + c1) * (2 * v * a * b + c2) /
                            ((s * s * (a * a + b * b) + c1) * (v * (a * a + b * b) + c2));
      for (int c = 0; c < 3; ++c) REQUIRE(map[(size_t(i) * w + j) * 3 + c] == Approx(expect).epsilon(1e-12));
      mean += 3 * expect;
    }
  mean /= double(map.size());
  // The interior reduces to the textbook (2ab + C1) / (a^2 + b^2 + C1).
  CHECK(map[(size_t(8) * w + 10) * 3] == Approx((2 * a * b + c1) / (a * a + b * b + c1)).epsilon(1e-12));
  const gss::ref::Loss l = gss::ref::image_loss(x, y, w, h, 0.2, false);
  CHECK(l.l1 == Approx(a - b).epsilon(1e-12));
  CHECK(l.ssim == Approx(mean).epsilon(1e-12));
  CHECK(l.loss == Approx(0.8 * (a - b) + 0.2 * (1 - mean)).epsilon(1e-12));
}

TEST_CASE("loss_ref L1-only gradient is sign / count", "[reference]") {
  const int w = 5, h = 4;
  const std::vector<double> x = random_image(w, h, 4), y = random_image(w, h, 5);
  const gss::ref::Loss l = gss::ref::image_loss(x, y, w, h, 0.0, true);
  const double n = double(x.size());
  for (size_t k = 0; k < x.size(); ++k) CHECK(l.v_render[k] == (x[k] > y[k] ? 1.0 : -1.0) / n);
}
