// Float64 reference of the L1 + SSIM training loss: the 2D window is applied directly (121 taps per
// output), and the gradient is the plain chain rule summed over every output the input touches.
#include "reference/loss_ref.h"

#include <cmath>

namespace gss::ref {
namespace {

constexpr int kRadius = 5;
constexpr double kC1 = 0.01 * 0.01;
constexpr double kC2 = 0.03 * 0.03;

// 2D window w[dy][dx] = g(dy) g(dx), g the normalized 1D Gaussian of sigma 1.5 (what the Inria code
// builds as the outer product of its 1D window).
struct Window {
  double w[2 * kRadius + 1][2 * kRadius + 1];
  Window() {
    double g[2 * kRadius + 1], sum = 0;
    for (int k = -kRadius; k <= kRadius; ++k) {
      g[k + kRadius] = std::exp(-double(k * k) / (2 * 1.5 * 1.5));
      sum += g[k + kRadius];
    }
    for (int a = 0; a <= 2 * kRadius; ++a)
      for (int b = 0; b <= 2 * kRadius; ++b) w[a][b] = g[a] / sum * (g[b] / sum);
  }
};

const Window& window() {
  static const Window win;
  return win;
}

size_t at(int width, int i, int j, int c) {
  return (size_t(i) * width + j) * 3 + c;
}

// Windowed statistics at one pixel and channel; pixels outside the image count as zero.
struct Stats {
  double mx = 0, my = 0, exx = 0, eyy = 0, exy = 0;
};

Stats local_stats(const std::vector<double>& x, const std::vector<double>& y, int width, int height, int i, int j,
                  int c) {
  const Window& win = window();
  Stats s;
  for (int di = -kRadius; di <= kRadius; ++di)
    for (int dj = -kRadius; dj <= kRadius; ++dj) {
      const int ii = i + di, jj = j + dj;
      if (ii < 0 || ii >= height || jj < 0 || jj >= width) continue;
      const double w = win.w[di + kRadius][dj + kRadius];
      const double a = x[at(width, ii, jj, c)], b = y[at(width, ii, jj, c)];
      s.mx += w * a;
      s.my += w * b;
      s.exx += w * a * a;
      s.eyy += w * b * b;
      s.exy += w * a * b;
    }
  return s;
}

double ssim_of(const Stats& s) {
  const double vx = s.exx - s.mx * s.mx, vy = s.eyy - s.my * s.my, cxy = s.exy - s.mx * s.my;
  return (2 * s.mx * s.my + kC1) * (2 * cxy + kC2) / ((s.mx * s.mx + s.my * s.my + kC1) * (vx + vy + kC2));
}

}  // namespace

double l1(const std::vector<double>& x, const std::vector<double>& y) {
  double s = 0;
  for (size_t k = 0; k < x.size(); ++k) s += std::fabs(x[k] - y[k]);
  return s / double(x.size());
}

std::vector<double> ssim_map(const std::vector<double>& x, const std::vector<double>& y, int width, int height) {
  std::vector<double> map(size_t(width) * height * 3);
  for (int i = 0; i < height; ++i)
    for (int j = 0; j < width; ++j)
      for (int c = 0; c < 3; ++c) map[at(width, i, j, c)] = ssim_of(local_stats(x, y, width, height, i, j, c));
  return map;
}

double ssim(const std::vector<double>& x, const std::vector<double>& y, int width, int height) {
  const std::vector<double> map = ssim_map(x, y, width, height);
  double s = 0;
  for (double v : map) s += v;
  return s / double(map.size());
}

Loss image_loss(const std::vector<double>& x, const std::vector<double>& y, int width, int height, double ssim_lambda,
                bool want_grad) {
  Loss out;
  out.l1 = l1(x, y);
  out.ssim = ssim(x, y, width, height);
  out.loss = (1 - ssim_lambda) * out.l1 + ssim_lambda * (1 - out.ssim);
  if (!want_grad) return out;

  const size_t n = x.size();
  const double dl_ds = -ssim_lambda / double(n);  // every map entry weighs -lambda / n in L
  // Per output pixel: dL/d(mx), dL/d(E[x^2]), dL/d(E[xy]) with the target's statistics held fixed.
  std::vector<double> g_mx(n), g_exx(n), g_exy(n);
  for (int i = 0; i < height; ++i)
    for (int j = 0; j < width; ++j)
      for (int c = 0; c < 3; ++c) {
        const Stats s = local_stats(x, y, width, height, i, j, c);
        const double num1 = 2 * s.mx * s.my + kC1;
        const double num2 = 2 * (s.exy - s.mx * s.my) + kC2;
        const double den1 = s.mx * s.mx + s.my * s.my + kC1;
        const double den2 = (s.exx - s.mx * s.mx) + (s.eyy - s.my * s.my) + kC2;
        const double den = den1 * den2;
        // Quotient rule on num1 num2 / (den1 den2), each factor's derivative w.r.t. each statistic:
        // d num1/d mx = 2 my, d num2/d mx = -2 my, d den1/d mx = 2 mx, d den2/d mx = -2 mx,
        // d den2/d exx = 1, d num2/d exy = 2.
        const double d_num_mx = 2 * s.my * num2 - 2 * s.my * num1;
        const double d_den_mx = 2 * s.mx * den2 - 2 * s.mx * den1;
        const size_t p = at(width, i, j, c);
        g_mx[p] = dl_ds * (d_num_mx * den - num1 * num2 * d_den_mx) / (den * den);
        g_exx[p] = dl_ds * (-num1 * num2 * den1) / (den * den);
        g_exy[p] = dl_ds * (2 * num1) / den;
      }

  // x at q feeds mx, E[x^2] and E[xy] of every output p within the window, with weight w(p - q).
  const Window& win = window();
  out.v_render.assign(n, 0.0);
  for (int i = 0; i < height; ++i)
    for (int j = 0; j < width; ++j)
      for (int c = 0; c < 3; ++c) {
        const size_t q = at(width, i, j, c);
        double g = 0;
        for (int di = -kRadius; di <= kRadius; ++di)
          for (int dj = -kRadius; dj <= kRadius; ++dj) {
            const int pi = i + di, pj = j + dj;
            if (pi < 0 || pi >= height || pj < 0 || pj >= width) continue;
            const double w = win.w[di + kRadius][dj + kRadius];
            const size_t p = at(width, pi, pj, c);
            g += w * (g_mx[p] + 2 * x[q] * g_exx[p] + y[q] * g_exy[p]);
          }
        const double d = x[q] - y[q];
        const double sign = d > 0 ? 1.0 : (d < 0 ? -1.0 : 0.0);
        out.v_render[q] = g + (1 - ssim_lambda) * sign / double(n);
      }
  return out;
}

}  // namespace gss::ref
