// Undistortion. With k3 = k4 = 0 the extra radial terms add exact zeros, so COLMAP's models give the same
// bits as before they existed.
#include "core/lens.h"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <vector>

namespace gss {

bool is_distorted(const LensParams& l) {
  return l.k1 != 0 || l.k2 != 0 || l.k3 != 0 || l.k4 != 0 || l.p1 != 0 || l.p2 != 0;
}

void distort(const LensParams& l, double u, double v, double* ud, double* vd) {
  const double r2 = u * u + v * v;
  const double radial = 1 + l.k1 * r2 + l.k2 * r2 * r2 + l.k3 * r2 * r2 * r2 + l.k4 * r2 * r2 * r2 * r2;
  *ud = u * radial + 2 * l.p1 * u * v + l.p2 * (r2 + 2 * u * u);
  *vd = v * radial + 2 * l.p2 * u * v + l.p1 * (r2 + 2 * v * v);
}

// Newton's method with the analytic Jacobian (COLMAP iterates the same fixed point with a numeric one;
// both converge to the same root for sane lenses).
void undistort(const LensParams& l, double ud, double vd, double* u, double* v) {
  double x = ud, y = vd;
  for (int it = 0; it < 100; ++it) {
    double fx, fy;
    distort(l, x, y, &fx, &fy);
    const double ex = fx - ud, ey = fy - vd;
    const double r2 = x * x + y * y;
    const double radial = 1 + l.k1 * r2 + l.k2 * r2 * r2 + l.k3 * r2 * r2 * r2 + l.k4 * r2 * r2 * r2 * r2;
    const double dradial = l.k1 + 2 * l.k2 * r2 + 3 * l.k3 * r2 * r2 + 4 * l.k4 * r2 * r2 * r2;  // d(radial)/d(r2)
    const double j00 = radial + x * dradial * 2 * x + 2 * l.p1 * y + l.p2 * 6 * x;
    const double j01 = x * dradial * 2 * y + 2 * l.p1 * x + l.p2 * 2 * y;
    const double j10 = y * dradial * 2 * x + 2 * l.p2 * y + l.p1 * 2 * x;
    const double j11 = radial + y * dradial * 2 * y + 2 * l.p2 * x + l.p1 * 6 * y;
    const double det = j00 * j11 - j01 * j10;
    if (!(std::abs(det) > 1e-300)) break;
    const double sx = (j11 * ex - j01 * ey) / det, sy = (j00 * ey - j10 * ex) / det;
    x -= sx;
    y -= sy;
    if (sx * sx + sy * sy < 1e-20) break;
  }
  *u = x;
  *v = y;
}

// The principal point scales with the frame; both borders of the distorted image are undistorted row by
// row and column by column to find how far the frame may shrink or grow.
LensParams undistorted_pinhole(const LensParams& l) {
  auto to_pinhole = [&](double px, double py, double* ox, double* oy) {
    double u, v;
    undistort(l, (px - l.cx) / l.fx, (py - l.cy) / l.fy, &u, &v);
    *ox = l.fx * u + l.cx;
    *oy = l.fy * v + l.cy;
  };
  const double big = std::numeric_limits<double>::max();
  double left_min = big, left_max = -big, right_min = big, right_max = -big;
  for (int y = 0; y < l.height; ++y) {
    double x0, y0, x1, y1;
    to_pinhole(0.5, y + 0.5, &x0, &y0);
    to_pinhole(l.width - 0.5, y + 0.5, &x1, &y1);
    left_min = std::min(left_min, x0);
    left_max = std::max(left_max, x0);
    right_min = std::min(right_min, x1);
    right_max = std::max(right_max, x1);
  }
  double top_min = big, top_max = -big, bottom_min = big, bottom_max = -big;
  for (int x = 0; x < l.width; ++x) {
    double x0, y0, x1, y1;
    to_pinhole(x + 0.5, 0.5, &x0, &y0);
    to_pinhole(x + 0.5, l.height - 0.5, &x1, &y1);
    top_min = std::min(top_min, y0);
    top_max = std::max(top_max, y0);
    bottom_min = std::min(bottom_min, y1);
    bottom_max = std::max(bottom_max, y1);
  }
  const double max_scale_x = std::max(l.cx / (l.cx - left_max), (l.width - 0.5 - l.cx) / (right_min - l.cx));
  const double max_scale_y = std::max(l.cy / (l.cy - top_max), (l.height - 0.5 - l.cy) / (bottom_min - l.cy));
  const double scale_x = std::clamp(1.0 / max_scale_x, 0.2, 2.0);
  const double scale_y = std::clamp(1.0 / max_scale_y, 0.2, 2.0);
  LensParams p;
  p.fx = l.fx;
  p.fy = l.fy;
  p.width = std::max(1, static_cast<int>(scale_x * l.width));
  p.height = std::max(1, static_cast<int>(scale_y * l.height));
  p.cx = l.cx * p.width / l.width;
  p.cy = l.cy * p.height / l.height;
  return p;
}

Image undistort_image(const Image& src, const LensParams& l, const LensParams& p) {
  const int C = src.channels;
  Image out;
  out.width = p.width;
  out.height = p.height;
  out.channels = C;
  out.pixels.assign(static_cast<size_t>(p.width) * p.height * C, 0.0f);  // [H, W, C]
  for (int y = 0; y < p.height; ++y) {
    for (int x = 0; x < p.width; ++x) {
      double ud, vd;
      distort(l, (x + 0.5 - p.cx) / p.fx, (y + 0.5 - p.cy) / p.fy, &ud, &vd);
      // Source position in pixel-centre coordinates (pixel i's centre at i).
      const double sx = std::clamp(l.fx * ud + l.cx - 0.5, 0.0, src.width - 1.0);
      const double sy = std::clamp(l.fy * vd + l.cy - 0.5, 0.0, src.height - 1.0);
      const int x0 = std::min(static_cast<int>(sx), src.width - 1), y0 = std::min(static_cast<int>(sy), src.height - 1);
      const int x1 = std::min(x0 + 1, src.width - 1), y1 = std::min(y0 + 1, src.height - 1);
      const float ax = static_cast<float>(sx - x0), ay = static_cast<float>(sy - y0);
      const float* a = &src.pixels[(static_cast<size_t>(y0) * src.width + x0) * C];
      const float* b = &src.pixels[(static_cast<size_t>(y0) * src.width + x1) * C];
      const float* c = &src.pixels[(static_cast<size_t>(y1) * src.width + x0) * C];
      const float* d = &src.pixels[(static_cast<size_t>(y1) * src.width + x1) * C];
      float* o = &out.pixels[(static_cast<size_t>(y) * p.width + x) * C];
      for (int k = 0; k < C; ++k) {
        o[k] = (1 - ay) * ((1 - ax) * a[k] + ax * b[k]) + ay * ((1 - ax) * c[k] + ax * d[k]);
      }
    }
  }
  return out;
}

}  // namespace gss
