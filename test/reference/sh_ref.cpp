// Float64 reference of gsplat's real SH colours (the Sloan "fast" basis of _eval_sh_bases_fast).
#include "reference/sh_ref.h"

#include <algorithm>
#include <cmath>

namespace gss::ref {
namespace {

constexpr double kNormEps = 1e-12;  // F.normalize eps

// Constants of the gsplat/Sloan basis (same numbers as gsplat's _eval_sh_bases_fast).
constexpr double kC0 = 0.2820947917738781;
constexpr double kC1 = -0.48860251190292;
constexpr double kC2a = -1.092548430592079;
constexpr double kC2b = 0.5462742152960395;
constexpr double kC2c = 0.9461746957575601;
constexpr double kC2d = 0.3153915652525201;
constexpr double kC3a = -2.285228997322329;
constexpr double kC3b = 0.4570457994644658;
constexpr double kC3c = 1.445305721320277;
constexpr double kC3d = -0.5900435899266435;
constexpr double kC3e = 1.865881662950577;
constexpr double kC3f = 1.119528997770346;

// Basis values b[16] and, if db is given, their partials db[k][0..2] w.r.t. the (normalized) x, y, z.
void eval_basis(int n_basis, double x, double y, double z, double b[16], double db[16][3]) {
  for (int k = 0; k < 16; ++k) {
    b[k] = 0;
    if (db) db[k][0] = db[k][1] = db[k][2] = 0;
  }
  b[0] = kC0;
  if (n_basis <= 1) return;
  b[1] = kC1 * y;
  b[2] = -kC1 * z;
  b[3] = kC1 * x;
  if (db) {
    db[1][1] = kC1;
    db[2][2] = -kC1;
    db[3][0] = kC1;
  }
  if (n_basis <= 4) return;
  const double z2 = z * z;
  const double c1 = x * x - y * y;  // cos(2 phi) part
  const double s1 = 2 * x * y;      // sin(2 phi) part
  b[4] = kC2b * s1;
  b[5] = kC2a * z * y;
  b[6] = kC2c * z2 - kC2d;
  b[7] = kC2a * z * x;
  b[8] = kC2b * c1;
  if (db) {
    db[4][0] = kC2b * 2 * y;
    db[4][1] = kC2b * 2 * x;
    db[5][1] = kC2a * z;
    db[5][2] = kC2a * y;
    db[6][2] = kC2c * 2 * z;
    db[7][0] = kC2a * z;
    db[7][2] = kC2a * x;
    db[8][0] = kC2b * 2 * x;
    db[8][1] = -kC2b * 2 * y;
  }
  if (n_basis <= 9) return;
  const double tmp_c = kC3a * z2 + kC3b;
  const double c2 = x * c1 - y * s1;  // x^3 - 3 x y^2
  const double s2 = x * s1 + y * c1;  // 3 x^2 y - y^3
  b[9] = kC3d * s2;
  b[10] = kC3c * z * s1;
  b[11] = tmp_c * y;
  b[12] = z * (kC3e * z2 - kC3f);
  b[13] = tmp_c * x;
  b[14] = kC3c * z * c1;
  b[15] = kC3d * c2;
  if (db) {
    db[9][0] = kC3d * 6 * x * y;
    db[9][1] = kC3d * 3 * (x * x - y * y);
    db[10][0] = kC3c * z * 2 * y;
    db[10][1] = kC3c * z * 2 * x;
    db[10][2] = kC3c * s1;
    db[11][1] = tmp_c;
    db[11][2] = 2 * kC3a * z * y;
    db[12][2] = 3 * kC3e * z2 - kC3f;
    db[13][0] = tmp_c;
    db[13][2] = 2 * kC3a * z * x;
    db[14][0] = kC3c * z * 2 * x;
    db[14][1] = -kC3c * z * 2 * y;
    db[14][2] = kC3c * c1;
    db[15][0] = kC3d * 3 * (x * x - y * y);
    db[15][1] = -kC3d * 6 * x * y;
  }
}

void normalize(const double* d, double u[3], double& len_clamped) {
  const double len = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
  len_clamped = std::max(len, kNormEps);
  for (int k = 0; k < 3; ++k) u[k] = d[k] / len_clamped;
}

}  // namespace

std::vector<double> sh_fwd(int degree, int K, const std::vector<double>& coeffs, const std::vector<double>& dirs) {
  const size_t n = dirs.size() / 3;
  const int n_basis = (degree + 1) * (degree + 1);
  std::vector<double> colors(n * 3);
  double b[16];
  for (size_t i = 0; i < n; ++i) {
    double u[3], len;
    normalize(&dirs[3 * i], u, len);
    eval_basis(n_basis, u[0], u[1], u[2], b, nullptr);
    for (int ch = 0; ch < 3; ++ch) {
      double s = 0;
      for (int k = 0; k < n_basis; ++k) s += b[k] * coeffs[(i * K + k) * 3 + ch];
      colors[3 * i + ch] = std::max(s + 0.5, 0.0);
    }
  }
  return colors;
}

ShGrads sh_bwd(int degree, int K, const std::vector<double>& coeffs, const std::vector<double>& dirs,
               const std::vector<double>& v_colors) {
  const size_t n = dirs.size() / 3;
  const int n_basis = (degree + 1) * (degree + 1);
  ShGrads out;
  out.v_coeffs.assign(n * K * 3, 0.0);
  out.v_dirs.assign(n * 3, 0.0);
  double b[16], db[16][3];
  for (size_t i = 0; i < n; ++i) {
    double u[3], len;
    normalize(&dirs[3 * i], u, len);
    eval_basis(n_basis, u[0], u[1], u[2], b, db);
    double v_u[3] = {0, 0, 0};
    for (int ch = 0; ch < 3; ++ch) {
      double s = 0;
      for (int k = 0; k < n_basis; ++k) s += b[k] * coeffs[(i * K + k) * 3 + ch];
      // clamp_min(., 0) passes the gradient where its input is >= 0 (torch semantics).
      const double v_sum = s + 0.5 >= 0.0 ? v_colors[3 * i + ch] : 0.0;
      for (int k = 0; k < n_basis; ++k) {
        out.v_coeffs[(i * K + k) * 3 + ch] = v_sum * b[k];
        const double w = v_sum * coeffs[(i * K + k) * 3 + ch];
        for (int a = 0; a < 3; ++a) v_u[a] += w * db[k][a];
      }
    }
    // u = d / max(|d|, eps): drop the radial component (unless the eps clamp is active).
    const double* d = &dirs[3 * i];
    const double raw = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    if (raw > kNormEps) {
      const double dot = v_u[0] * u[0] + v_u[1] * u[1] + v_u[2] * u[2];
      for (int a = 0; a < 3; ++a) out.v_dirs[3 * i + a] = (v_u[a] - u[a] * dot) / len;
    } else {
      for (int a = 0; a < 3; ++a) out.v_dirs[3 * i + a] = v_u[a] / kNormEps;
    }
  }
  return out;
}

}  // namespace gss::ref
