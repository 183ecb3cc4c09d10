// Float64 reference of gsplat 1.5.3 _fully_fused_projection (pinhole), forward and hand-derived VJP.
#include "reference/project_ref.h"

#include <algorithm>
#include <cmath>

namespace gss::ref {
namespace {

constexpr double kNormEps = 1e-12;  // F.normalize eps
constexpr double kDetMin = 1e-10;   // det clamp of the dilated 2D covariance

using Mat3 = double[3][3];

void mat_mul(const Mat3 a, const Mat3 b, Mat3 out) {
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      double s = 0;
      for (int k = 0; k < 3; ++k) s += a[i][k] * b[k][j];
      out[i][j] = s;
    }
}

void mat_mul_bt(const Mat3 a, const Mat3 b, Mat3 out) {  // a b^T
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      double s = 0;
      for (int k = 0; k < 3; ++k) s += a[i][k] * b[j][k];
      out[i][j] = s;
    }
}

void mat_mul_at(const Mat3 a, const Mat3 b, Mat3 out) {  // a^T b
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      double s = 0;
      for (int k = 0; k < 3; ++k) s += a[k][i] * b[k][j];
      out[i][j] = s;
    }
}

// Rotation from a normalized quaternion (w, x, y, z).
void quat_to_rotmat(const double q[4], Mat3 r) {
  const double w = q[0], x = q[1], y = q[2], z = q[3];
  r[0][0] = 1 - 2 * (y * y + z * z);
  r[0][1] = 2 * (x * y - w * z);
  r[0][2] = 2 * (x * z + w * y);
  r[1][0] = 2 * (x * y + w * z);
  r[1][1] = 1 - 2 * (x * x + z * z);
  r[1][2] = 2 * (y * z - w * x);
  r[2][0] = 2 * (x * z - w * y);
  r[2][1] = 2 * (y * z + w * x);
  r[2][2] = 1 - 2 * (x * x + y * y);
}

// VJP of quat_to_rotmat: v_r [3][3] -> v_q (w.r.t. the normalized quaternion).
void quat_to_rotmat_vjp(const double q[4], const Mat3 v, double v_q[4]) {
  const double w = q[0], x = q[1], y = q[2], z = q[3];
  v_q[0] = 2 * (-z * v[0][1] + y * v[0][2] + z * v[1][0] - x * v[1][2] - y * v[2][0] + x * v[2][1]);
  v_q[1] = 2 * (y * v[0][1] + z * v[0][2] + y * v[1][0] - 2 * x * v[1][1] - w * v[1][2] + z * v[2][0] +
                w * v[2][1] - 2 * x * v[2][2]);
  v_q[2] = 2 * (-2 * y * v[0][0] + x * v[0][1] + w * v[0][2] + x * v[1][0] + z * v[1][2] - w * v[2][0] +
                z * v[2][1] - 2 * y * v[2][2]);
  v_q[3] = 2 * (-2 * z * v[0][0] - w * v[0][1] + x * v[0][2] + w * v[1][0] - 2 * z * v[1][1] + y * v[1][2] +
                x * v[2][0] + y * v[2][1]);
}

void view_rotation(const Camera& cam, Mat3 r, double t[3]) {
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) r[i][j] = cam.viewmat[4 * i + j];
    t[i] = cam.viewmat[4 * i + 3];
  }
}

// Everything the forward computes for one Gaussian, kept for the backward.
struct GaussState {
  double qn[4], qnorm;     // normalized quaternion and the (clamped) norm it was divided by
  double s[3];             // scales
  Mat3 rot, m, cov3d;      // R, M = R S, Sigma = M M^T
  double t[3];             // camera-space mean
  Mat3 cov_cam;            // Rv Sigma Rv^T
  double ux, uy;           // tx/tz, ty/tz before the clamp
  bool in_x, in_y;         // clamp inactive (torch.clamp passes gradient on the closed range)
  double txc, tyc;         // clamped tz * clamp(tx/tz), tz * clamp(ty/tz)
  double j[2][3];          // EWA Jacobian
  double c2[2][2];         // dilated 2D covariance
  double det;              // clamped determinant
  bool det_clamped;
  double mean2d[2], depth, conic[3];
  int radius[2];
};

void forward_one(const double* mean, const double* quat, const double* log_scale, const Camera& cam,
                 const ProjectParams& p, GaussState& g) {
  const double qn2 = quat[0] * quat[0] + quat[1] * quat[1] + quat[2] * quat[2] + quat[3] * quat[3];
  g.qnorm = std::max(std::sqrt(qn2), kNormEps);
  for (int k = 0; k < 4; ++k) g.qn[k] = quat[k] / g.qnorm;
  quat_to_rotmat(g.qn, g.rot);
  for (int k = 0; k < 3; ++k) g.s[k] = std::exp(log_scale[k]);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) g.m[i][j] = g.rot[i][j] * g.s[j];
  mat_mul_bt(g.m, g.m, g.cov3d);

  Mat3 rv;
  double tv[3];
  view_rotation(cam, rv, tv);
  for (int i = 0; i < 3; ++i) g.t[i] = rv[i][0] * mean[0] + rv[i][1] * mean[1] + rv[i][2] * mean[2] + tv[i];
  Mat3 tmp;
  mat_mul(rv, g.cov3d, tmp);
  mat_mul_bt(tmp, rv, g.cov_cam);

  const double tx = g.t[0], ty = g.t[1], tz = g.t[2];
  const double tan_fovx = 0.5 * cam.width / cam.fx, tan_fovy = 0.5 * cam.height / cam.fy;
  const double lim_x_pos = (cam.width - cam.cx) / cam.fx + 0.3 * tan_fovx;
  const double lim_x_neg = cam.cx / cam.fx + 0.3 * tan_fovx;
  const double lim_y_pos = (cam.height - cam.cy) / cam.fy + 0.3 * tan_fovy;
  const double lim_y_neg = cam.cy / cam.fy + 0.3 * tan_fovy;
  g.ux = tx / tz;
  g.uy = ty / tz;
  g.in_x = g.ux >= -lim_x_neg && g.ux <= lim_x_pos;
  g.in_y = g.uy >= -lim_y_neg && g.uy <= lim_y_pos;
  g.txc = tz * std::clamp(g.ux, -lim_x_neg, lim_x_pos);
  g.tyc = tz * std::clamp(g.uy, -lim_y_neg, lim_y_pos);
  const double tz2 = tz * tz;
  g.j[0][0] = cam.fx / tz;
  g.j[0][1] = 0;
  g.j[0][2] = -cam.fx * g.txc / tz2;
  g.j[1][0] = 0;
  g.j[1][1] = cam.fy / tz;
  g.j[1][2] = -cam.fy * g.tyc / tz2;

  for (int a = 0; a < 2; ++a)
    for (int b = 0; b < 2; ++b) {
      double s = 0;
      for (int k = 0; k < 3; ++k)
        for (int l = 0; l < 3; ++l) s += g.j[a][k] * g.cov_cam[k][l] * g.j[b][l];
      g.c2[a][b] = s;
    }
  g.c2[0][0] += p.eps2d;
  g.c2[1][1] += p.eps2d;
  const double det = g.c2[0][0] * g.c2[1][1] - g.c2[0][1] * g.c2[1][0];
  g.det_clamped = det < kDetMin;
  g.det = g.det_clamped ? kDetMin : det;
  g.conic[0] = g.c2[1][1] / g.det;
  g.conic[1] = -(g.c2[0][1] + g.c2[1][0]) / 2.0 / g.det;
  g.conic[2] = g.c2[0][0] / g.det;

  g.mean2d[0] = cam.fx * tx / tz + cam.cx;  // the unclamped mean
  g.mean2d[1] = cam.fy * ty / tz + cam.cy;
  g.depth = tz;

  double rx = std::ceil(3.33 * std::sqrt(g.c2[0][0]));
  double ry = std::ceil(3.33 * std::sqrt(g.c2[1][1]));
  const bool valid = g.det > 0 && tz > p.near_plane && tz < p.far_plane;
  if (!valid) rx = ry = 0;
  const bool inside = g.mean2d[0] + rx > 0 && g.mean2d[0] - rx < cam.width && g.mean2d[1] + ry > 0 &&
                      g.mean2d[1] - ry < cam.height;
  if (!inside) rx = ry = 0;
  g.radius[0] = static_cast<int>(rx);
  g.radius[1] = static_cast<int>(ry);
}

}  // namespace

void camera_center(const Camera& cam, double out[3]) {
  // inverse([R t; 0 1]) = [R^-1, -R^-1 t; 0 1]: a true inverse (adjugate / det), not R^T, as torch.inverse.
  Mat3 r;
  double t[3];
  view_rotation(cam, r, t);
  const double c00 = r[1][1] * r[2][2] - r[1][2] * r[2][1];
  const double c01 = r[1][2] * r[2][0] - r[1][0] * r[2][2];
  const double c02 = r[1][0] * r[2][1] - r[1][1] * r[2][0];
  const double det = r[0][0] * c00 + r[0][1] * c01 + r[0][2] * c02;
  Mat3 inv;
  inv[0][0] = c00 / det;
  inv[1][0] = c01 / det;
  inv[2][0] = c02 / det;
  inv[0][1] = (r[0][2] * r[2][1] - r[0][1] * r[2][2]) / det;
  inv[1][1] = (r[0][0] * r[2][2] - r[0][2] * r[2][0]) / det;
  inv[2][1] = (r[0][1] * r[2][0] - r[0][0] * r[2][1]) / det;
  inv[0][2] = (r[0][1] * r[1][2] - r[0][2] * r[1][1]) / det;
  inv[1][2] = (r[0][2] * r[1][0] - r[0][0] * r[1][2]) / det;
  inv[2][2] = (r[0][0] * r[1][1] - r[0][1] * r[1][0]) / det;
  for (int i = 0; i < 3; ++i) out[i] = -(inv[i][0] * t[0] + inv[i][1] * t[1] + inv[i][2] * t[2]);
}

Projection project_fwd(const std::vector<double>& means, const std::vector<double>& quats,
                       const std::vector<double>& log_scales, const Camera& cam, const ProjectParams& params) {
  const size_t n = means.size() / 3;
  Projection out;
  out.covars3d.resize(n * 9);
  out.means2d.resize(n * 2);
  out.depths.resize(n);
  out.conics.resize(n * 3);
  out.radii.resize(n * 2);
  GaussState g;
  for (size_t i = 0; i < n; ++i) {
    forward_one(&means[3 * i], &quats[4 * i], &log_scales[3 * i], cam, params, g);
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) out.covars3d[9 * i + 3 * a + b] = g.cov3d[a][b];
    out.means2d[2 * i] = g.mean2d[0];
    out.means2d[2 * i + 1] = g.mean2d[1];
    out.depths[i] = g.depth;
    for (int k = 0; k < 3; ++k) out.conics[3 * i + k] = g.conic[k];
    out.radii[2 * i] = g.radius[0];
    out.radii[2 * i + 1] = g.radius[1];
  }
  return out;
}

ProjectGrads project_bwd(const std::vector<double>& means, const std::vector<double>& quats,
                         const std::vector<double>& log_scales, const Camera& cam, const ProjectParams& params,
                         const std::vector<double>& v_means2d, const std::vector<double>& v_conics,
                         const std::vector<double>& v_depths) {
  const size_t n = means.size() / 3;
  ProjectGrads out;
  out.v_means.assign(n * 3, 0.0);
  out.v_quats.assign(n * 4, 0.0);
  out.v_log_scales.assign(n * 3, 0.0);
  Mat3 rv;
  double tv[3];
  view_rotation(cam, rv, tv);
  GaussState g;
  for (size_t i = 0; i < n; ++i) {
    forward_one(&means[3 * i], &quats[4 * i], &log_scales[3 * i], cam, params, g);
    if (g.radius[0] == 0 && g.radius[1] == 0) continue;  // culled: no gradient
    const double tx = g.t[0], ty = g.t[1], tz = g.t[2];
    const double tz2 = tz * tz, tz3 = tz2 * tz;
    double v_t[3] = {0, 0, 0};

    // means2d = (fx tx / tz + cx, fy ty / tz + cy) and depth = tz.
    const double vu = v_means2d[2 * i], vv = v_means2d[2 * i + 1];
    v_t[0] += vu * cam.fx / tz;
    v_t[1] += vv * cam.fy / tz;
    v_t[2] += -vu * cam.fx * tx / tz2 - vv * cam.fy * ty / tz2 + v_depths[i];

    // conic = (c11, -(c01 + c10) / 2, c00) / det with det = c00 c11 - c01 c10 (clamped: constant).
    const double va = v_conics[3 * i], vb = v_conics[3 * i + 1], vc = v_conics[3 * i + 2];
    const double c00 = g.c2[0][0], c01 = g.c2[0][1], c10 = g.c2[1][0], c11 = g.c2[1][1];
    const double det = g.det, det2 = det * det;
    const double v_det = g.det_clamped ? 0.0 : (-va * c11 + vb * (c01 + c10) / 2.0 - vc * c00) / det2;
    double v_c2[2][2];
    v_c2[0][0] = vc / det + v_det * c11;
    v_c2[1][1] = va / det + v_det * c00;
    v_c2[0][1] = -vb / (2.0 * det) - v_det * c10;
    v_c2[1][0] = -vb / (2.0 * det) - v_det * c01;

    // cov2d = J C J^T: v_J = G J C^T + G^T J C, v_C = J^T G J.
    double v_j[2][3] = {{0, 0, 0}, {0, 0, 0}};
    for (int a = 0; a < 2; ++a)
      for (int k = 0; k < 3; ++k) {
        double s = 0;
        for (int b = 0; b < 2; ++b)
          for (int l = 0; l < 3; ++l)
            s += v_c2[a][b] * g.j[b][l] * g.cov_cam[k][l] + v_c2[b][a] * g.j[b][l] * g.cov_cam[l][k];
        v_j[a][k] = s;
      }
    Mat3 v_cc;
    for (int k = 0; k < 3; ++k)
      for (int l = 0; l < 3; ++l) {
        double s = 0;
        for (int a = 0; a < 2; ++a)
          for (int b = 0; b < 2; ++b) s += g.j[a][k] * v_c2[a][b] * g.j[b][l];
        v_cc[k][l] = s;
      }

    // J = [[fx/tz, 0, -fx txc/tz^2], [0, fy/tz, -fy tyc/tz^2]], tz^2 from the unclamped tz.
    v_t[2] += -v_j[0][0] * cam.fx / tz2 - v_j[1][1] * cam.fy / tz2 + v_j[0][2] * 2 * cam.fx * g.txc / tz3 +
              v_j[1][2] * 2 * cam.fy * g.tyc / tz3;
    const double v_txc = -v_j[0][2] * cam.fx / tz2;
    const double v_tyc = -v_j[1][2] * cam.fy / tz2;
    // txc = tz clamp(tx / tz): inside the range it equals tx (d/dtz = 0); outside it is tz * limit.
    if (g.in_x) {
      v_t[0] += v_txc;
    } else {
      v_t[2] += v_txc * g.txc / tz;
    }
    if (g.in_y) {
      v_t[1] += v_tyc;
    } else {
      v_t[2] += v_tyc * g.tyc / tz;
    }

    // t = Rv mean + tv
    for (int k = 0; k < 3; ++k) out.v_means[3 * i + k] = rv[0][k] * v_t[0] + rv[1][k] * v_t[1] + rv[2][k] * v_t[2];

    // C = Rv Sigma Rv^T: v_Sigma = Rv^T v_C Rv.
    Mat3 tmp, v_sigma;
    mat_mul_at(rv, v_cc, tmp);
    mat_mul(tmp, rv, v_sigma);
    // Sigma = M M^T: v_M = (v_Sigma + v_Sigma^T) M.
    Mat3 v_m;
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) {
        double s = 0;
        for (int k = 0; k < 3; ++k) s += (v_sigma[a][k] + v_sigma[k][a]) * g.m[k][b];
        v_m[a][b] = s;
      }
    // M = R diag(s)
    Mat3 v_r;
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) v_r[a][b] = v_m[a][b] * g.s[b];
    for (int b = 0; b < 3; ++b) {
      double v_s = 0;
      for (int a = 0; a < 3; ++a) v_s += v_m[a][b] * g.rot[a][b];
      out.v_log_scales[3 * i + b] = v_s * g.s[b];  // s = exp(log s)
    }
    double v_qn[4];
    quat_to_rotmat_vjp(g.qn, v_r, v_qn);
    // qn = q / max(|q|, eps): the projection removes the radial part, unless the eps clamp is active.
    const double* q = &quats[4 * i];
    const double qlen = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    if (qlen > kNormEps) {
      const double dot = v_qn[0] * g.qn[0] + v_qn[1] * g.qn[1] + v_qn[2] * g.qn[2] + v_qn[3] * g.qn[3];
      for (int k = 0; k < 4; ++k) out.v_quats[4 * i + k] = (v_qn[k] - g.qn[k] * dot) / g.qnorm;
    } else {
      for (int k = 0; k < 4; ++k) out.v_quats[4 * i + k] = v_qn[k] / kNormEps;
    }
  }
  return out;
}

}  // namespace gss::ref
