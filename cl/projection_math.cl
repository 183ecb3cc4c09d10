// The projection's per-Gaussian math, shared by every kernel that decides what a camera sees: project_fwd
// and project_bwd (project.cl), project_visible (gather.cl), split_counts (image_split.cl) and cull_exact
// (cull.cl) all include it, so the rule that keeps a Gaussian is written once. No kernels.
// gsplat's fully fused pinhole projection: covariance from the normalized quaternion and exp(log-scale),
// EWA splatting with the Jacobian's x/z, y/z clamped to the frustum widened by 30%, eps2d dilation,
// near/far culling, conic and per-axis radius.

typedef struct {
  float3 p;       // camera-space mean
  float4 qn;      // normalized quaternion
  float inv_qnorm, qclamped;
  float3 s;       // exp(log-scale)
  mat3 R;         // rotation of qn
  mat3 cov_cam;   // Rv Sigma Rv^T
  float tx, ty;   // clamped camera-space x, y used by the Jacobian (as x/z, y/z times z)
  int clamped_x, clamped_y;
  float lim_x, lim_y;  // the limit hit, signed, where clamped
  float J00, J02, J11, J12;
  float3 cov2d;   // dilated (a, b, c) of [[a, b], [b, c]]
  float det;
} Projected;

inline mat3 view_rotation(float16 v) {
  mat3 r;
  r.m[0] = v.s0; r.m[1] = v.s1; r.m[2] = v.s2;
  r.m[3] = v.s4; r.m[4] = v.s5; r.m[5] = v.s6;
  r.m[6] = v.s8; r.m[7] = v.s9; r.m[8] = v.sa;
  return r;
}

inline float3 mat3_apply(mat3 a, float3 x) {
  return (float3)(a.m[0] * x.x + a.m[1] * x.y + a.m[2] * x.z, a.m[3] * x.x + a.m[4] * x.y + a.m[5] * x.z,
                  a.m[6] * x.x + a.m[7] * x.y + a.m[8] * x.z);
}

inline float3 mat3_apply_transposed(mat3 a, float3 x) {
  return (float3)(a.m[0] * x.x + a.m[3] * x.y + a.m[6] * x.z, a.m[1] * x.x + a.m[4] * x.y + a.m[7] * x.z,
                  a.m[2] * x.x + a.m[5] * x.y + a.m[8] * x.z);
}

// Error-free transforms (Ogita, Rump, Oishi 2005): a * b = p + e and a + b = s + e exactly in float.
inline float2 two_prod(float a, float b) {
  const float p = a * b;
  return (float2)(p, fma(a, b, -p));
}
inline float2 two_sum(float a, float b) {
  const float s = a + b, bb = s - a;
  return (float2)(s, (a - (s - bb)) + (b - bb));
}

// r . m + t as if computed in twice the precision, then rounded (Dot2). A world position far from the
// origin (say 1e5) makes r . m and t large and nearly opposite: in plain float their sum keeps only the
// absolute error of ~1e5 * 2^-24 = 0.006 of each term, far above the Gaussian's size. Compensated, the
// camera-space coordinate is accurate to its own rounding. (-cl-fast-relaxed-math may reassociate this
// away; fast-math builds accept the plain error.)
inline float dot3_plus(float3 r, float3 m, float t) {
  float2 p = two_prod(r.x, m.x);
  float s = p.x, c = p.y;
  p = two_prod(r.y, m.y);
  float2 q = two_sum(s, p.x);
  s = q.x;
  c += q.y + p.y;
  p = two_prod(r.z, m.z);
  q = two_sum(s, p.x);
  s = q.x;
  c += q.y + p.y;
  q = two_sum(s, t);
  return q.x + (c + q.y);
}

inline Projected project_one(float3 mean, float4 quat, float3 log_scale, float16 viewmat, float4 intrin, int width,
                             int height, float eps2d) {
  Projected o;
  const mat3 Rv = view_rotation(viewmat);
  o.p = (float3)(dot3_plus(viewmat.s012, mean, viewmat.s3), dot3_plus(viewmat.s456, mean, viewmat.s7),
                 dot3_plus(viewmat.s89a, mean, viewmat.sb));
  o.qn = normalize_quat(quat, &o.inv_qnorm);
  o.qclamped = sqrt(dot(quat, quat)) < 1e-12f ? 1.f : 0.f;
  o.s = GSS_EXP(log_scale);
  o.R = quat_to_rotmat(o.qn);
  mat3 M = o.R;  // M = R S
  for (int i = 0; i < 3; ++i) {
    M.m[3 * i] *= o.s.x;
    M.m[3 * i + 1] *= o.s.y;
    M.m[3 * i + 2] *= o.s.z;
  }
  const mat3 cov = mat3_mul(M, mat3_transpose(M));
  o.cov_cam = mat3_mul(mat3_mul(Rv, cov), mat3_transpose(Rv));

  const float fx = intrin.x, fy = intrin.y, cx = intrin.z, cy = intrin.w;
  const float z = o.p.z, rz = 1.f / z;
  const float tan_fovx = 0.5f * width / fx, tan_fovy = 0.5f * height / fy;
  const float lim_x_pos = (width - cx) / fx + 0.3f * tan_fovx, lim_x_neg = cx / fx + 0.3f * tan_fovx;
  const float lim_y_pos = (height - cy) / fy + 0.3f * tan_fovy, lim_y_neg = cy / fy + 0.3f * tan_fovy;
  const float xz = o.p.x * rz, yz = o.p.y * rz;
  o.clamped_x = xz < -lim_x_neg || xz > lim_x_pos;
  o.clamped_y = yz < -lim_y_neg || yz > lim_y_pos;
  o.lim_x = xz < -lim_x_neg ? -lim_x_neg : lim_x_pos;
  o.lim_y = yz < -lim_y_neg ? -lim_y_neg : lim_y_pos;
  o.tx = o.clamped_x ? z * o.lim_x : o.p.x;
  o.ty = o.clamped_y ? z * o.lim_y : o.p.y;
  o.J00 = fx * rz;
  o.J02 = -fx * o.tx * rz * rz;
  o.J11 = fy * rz;
  o.J12 = -fy * o.ty * rz * rz;
  // cov2d = J C J^T with J = [[J00, 0, J02], [0, J11, J12]]
  const float* C = o.cov_cam.m;
  const float a = o.J00 * (o.J00 * C[0] + o.J02 * C[2]) + o.J02 * (o.J00 * C[6] + o.J02 * C[8]);
  const float b = o.J00 * (o.J11 * C[1] + o.J12 * C[2]) + o.J02 * (o.J11 * C[7] + o.J12 * C[8]);
  const float c = o.J11 * (o.J11 * C[4] + o.J12 * C[5]) + o.J12 * (o.J11 * C[7] + o.J12 * C[8]);
  o.cov2d = (float3)(a + eps2d, b, c + eps2d);
  o.det = fmax(o.cov2d.x * o.cov2d.z - o.cov2d.y * o.cov2d.y, 1e-10f);
  return o;
}

inline float2 projected_mean(Projected o, float4 intrin) {
  const float rz = 1.f / o.p.z;
  return (float2)(intrin.x * o.p.x * rz + intrin.z, intrin.y * o.p.y * rz + intrin.w);
}

// Per-axis radius ceil(3.33 sigma), or (0, 0) outside the near/far range or when the radius box misses
// the image (gsplat's rule, strict inequalities).
inline int2 visible_radii(Projected o, float4 intrin, int width, int height, float near_plane, float far_plane) {
  const float2 m2d = projected_mean(o, intrin);
  const float rx = ceil(3.33f * sqrt(o.cov2d.x)), ry = ceil(3.33f * sqrt(o.cov2d.z));
  const bool visible = o.p.z > near_plane && o.p.z < far_plane && m2d.x + rx > 0.f && m2d.x - rx < width &&
                       m2d.y + ry > 0.f && m2d.y - ry < height;
  return visible ? (int2)((int)rx, (int)ry) : (int2)(0, 0);
}

// The conic (inverse of the dilated 2D covariance) as project_fwd stores it.
inline float3 projected_conic(Projected o) {
  const float inv_det = 1.f / o.det;
  return (float3)(o.cov2d.z * inv_det, -o.cov2d.y * inv_det, o.cov2d.x * inv_det);
}

// A Gaussian's projection packed in 8 floats (cull_exact keeps it for project_unpack): mean2d x, y, depth,
// conic a, b, c, radii x, y (int bits).
inline void store_projection(Projected o, float4 intrin, int2 radii, size_t i, __global float* out) {
  const float2 m = projected_mean(o, intrin);
  const float3 q = projected_conic(o);
  vstore8((float8)(m.x, m.y, o.p.z, q.x, q.y, q.z, as_float(radii.x), as_float(radii.y)), i, out);
}

// The culling rule of a window = (x0, y0, x1, y1): non-zero radii and a radius box that meets it, strict
// inequalities as in visible_radii (window_clip in window.cl applies the same rule).
inline bool box_meets_window(float2 m, int2 r, int4 window) {
  return r.x > 0 && m.x + r.x > window.x && m.x - r.x < window.z && m.y + r.y > window.y && m.y - r.y < window.w;
}

// ---- The same math on lanes (cl/lanes.cl): one Gaussian per lane, the same operations in the same order.

#include "lanes.cl"

typedef struct {
  lanef m[9];
} lmat3;

LANES_INLINE lmat3 lmat3_broadcast(mat3 a) {
  lmat3 r;
  for (int i = 0; i < 9; ++i) r.m[i] = (lanef)(a.m[i]);
  return r;
}

LANES_INLINE lmat3 lmat3_mul(lmat3 a, lmat3 b) {
  lmat3 r;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      r.m[3 * i + j] = a.m[3 * i] * b.m[j] + a.m[3 * i + 1] * b.m[3 + j] + a.m[3 * i + 2] * b.m[6 + j];
  return r;
}

LANES_INLINE lmat3 lmat3_transpose(lmat3 a) {
  lmat3 r;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) r.m[3 * i + j] = a.m[3 * j + i];
  return r;
}

// A quaternion (w, x, y, z) per lane.
typedef struct {
  lanef w, x, y, z;
} lquat;

// dot() of the float4s (w, x, y, z) as PoCL computes it: rounded products, summed in pairs.
LANES_INLINE lanef lquat_dot(lquat a, lquat b) {
  const lanef pw = a.w * b.w, px = a.x * b.x, py = a.y * b.y, pz = a.z * b.z;  // separate: not fused
  return (pw + px) + (py + pz);
}

LANES_INLINE lmat3 lquat_to_rotmat(lquat q) {
  const lanef w = q.w, x = q.x, y = q.y, z = q.z;
  lmat3 r;
  r.m[0] = 1.f - 2.f * (y * y + z * z);
  r.m[1] = 2.f * (x * y - w * z);
  r.m[2] = 2.f * (x * z + w * y);
  r.m[3] = 2.f * (x * y + w * z);
  r.m[4] = 1.f - 2.f * (x * x + z * z);
  r.m[5] = 2.f * (y * z - w * x);
  r.m[6] = 2.f * (x * z - w * y);
  r.m[7] = 2.f * (y * z + w * x);
  r.m[8] = 1.f - 2.f * (x * x + y * y);
  return r;
}

LANES_INLINE lquat lquat_to_rotmat_vjp(lquat q, lmat3 v_r) {
  const lanef w = q.w, x = q.x, y = q.y, z = q.z;
  const lanef* g = v_r.m;
  lquat v;
  v.w = 2.f * (x * (g[7] - g[5]) + y * (g[2] - g[6]) + z * (g[3] - g[1]));
  v.x = 2.f * (-2.f * x * (g[4] + g[8]) + y * (g[3] + g[1]) + z * (g[6] + g[2]) + w * (g[7] - g[5]));
  v.y = 2.f * (x * (g[3] + g[1]) - 2.f * y * (g[0] + g[8]) + z * (g[7] + g[5]) + w * (g[2] - g[6]));
  v.z = 2.f * (x * (g[6] + g[2]) + y * (g[7] + g[5]) - 2.f * z * (g[0] + g[4]) + w * (g[3] - g[1]));
  return v;
}

LANES_INLINE lanef two_prod_l(lanef a, lanef b, lanef* e) {
  const lanef p = a * b;
  *e = fma(a, b, -p);
  return p;
}
LANES_INLINE lanef two_sum_l(lanef a, lanef b, lanef* e) {
  const lanef s = a + b, bb = s - a;
  *e = (a - (s - bb)) + (b - bb);
  return s;
}

// dot3_plus on lanes: r . m + t with r, t the view's (the same for every lane).
LANES_INLINE lanef dot3_plus_l(float3 r, lanef mx, lanef my, lanef mz, float t) {
  lanef pe, qe;
  lanef p = two_prod_l((lanef)(r.x), mx, &pe);
  lanef s = p, c = pe;
  p = two_prod_l((lanef)(r.y), my, &pe);
  lanef q = two_sum_l(s, p, &qe);
  s = q;
  c += qe + pe;
  p = two_prod_l((lanef)(r.z), mz, &pe);
  q = two_sum_l(s, p, &qe);
  s = q;
  c += qe + pe;
  q = two_sum_l(s, (lanef)(t), &qe);
  return q + (c + qe);
}

typedef struct {
  lanef px, py, pz;  // camera-space mean
  lquat qn;          // normalized quaternion
  lanef inv_qnorm, qclamped;
  lanef sx, sy, sz;  // exp(log-scale)
  lmat3 R, cov_cam;
  lanef tx, ty;
  lanei clamped_x, clamped_y;
  lanef lim_x, lim_y;
  lanef J00, J02, J11, J12;
  lanef a, b, c;  // dilated 2D covariance
  lanef det;
} ProjectedLanes;

LANES_INLINE ProjectedLanes project_lanes(lanef mx, lanef my, lanef mz, lquat quat, lanef lsx, lanef lsy, lanef lsz,
                                    float16 viewmat, float4 intrin, int width, int height, float eps2d) {
  ProjectedLanes o;
  const lmat3 Rv = lmat3_broadcast(view_rotation(viewmat));
  o.px = dot3_plus_l(viewmat.s012, mx, my, mz, viewmat.s3);
  o.py = dot3_plus_l(viewmat.s456, mx, my, mz, viewmat.s7);
  o.pz = dot3_plus_l(viewmat.s89a, mx, my, mz, viewmat.sb);
  const lanef qnorm = sqrt(lquat_dot(quat, quat));
  o.inv_qnorm = 1.f / fmax(qnorm, 1e-12f);
  o.qn.w = quat.w * o.inv_qnorm;
  o.qn.x = quat.x * o.inv_qnorm;
  o.qn.y = quat.y * o.inv_qnorm;
  o.qn.z = quat.z * o.inv_qnorm;
  o.qclamped = select((lanef)(0.f), (lanef)(1.f), qnorm < 1e-12f);
  o.sx = lsx;
  o.sy = lsy;
  o.sz = lsz;
  exp3_lanes(&o.sx, &o.sy, &o.sz);
  o.R = lquat_to_rotmat(o.qn);
  lmat3 M = o.R;  // M = R S
  for (int i = 0; i < 3; ++i) {
    M.m[3 * i] *= o.sx;
    M.m[3 * i + 1] *= o.sy;
    M.m[3 * i + 2] *= o.sz;
  }
  const lmat3 cov = lmat3_mul(M, lmat3_transpose(M));
  o.cov_cam = lmat3_mul(lmat3_mul(Rv, cov), lmat3_transpose(Rv));

  const float fx = intrin.x, fy = intrin.y, cx = intrin.z, cy = intrin.w;
  const lanef z = o.pz, rz = 1.f / z;
  const float tan_fovx = 0.5f * width / fx, tan_fovy = 0.5f * height / fy;
  const float lim_x_pos = (width - cx) / fx + 0.3f * tan_fovx, lim_x_neg = cx / fx + 0.3f * tan_fovx;
  const float lim_y_pos = (height - cy) / fy + 0.3f * tan_fovy, lim_y_neg = cy / fy + 0.3f * tan_fovy;
  const lanef xz = o.px * rz, yz = o.py * rz;
  o.clamped_x = xz < -lim_x_neg || xz > lim_x_pos;
  o.clamped_y = yz < -lim_y_neg || yz > lim_y_pos;
  o.lim_x = select((lanef)(lim_x_pos), (lanef)(-lim_x_neg), xz < -lim_x_neg);
  o.lim_y = select((lanef)(lim_y_pos), (lanef)(-lim_y_neg), yz < -lim_y_neg);
  o.tx = select(o.px, z * o.lim_x, o.clamped_x);
  o.ty = select(o.py, z * o.lim_y, o.clamped_y);
  o.J00 = fx * rz;
  o.J02 = -fx * o.tx * rz * rz;
  o.J11 = fy * rz;
  o.J12 = -fy * o.ty * rz * rz;
  const lanef* C = o.cov_cam.m;
  const lanef a = o.J00 * (o.J00 * C[0] + o.J02 * C[2]) + o.J02 * (o.J00 * C[6] + o.J02 * C[8]);
  const lanef b = o.J00 * (o.J11 * C[1] + o.J12 * C[2]) + o.J02 * (o.J11 * C[7] + o.J12 * C[8]);
  const lanef c = o.J11 * (o.J11 * C[4] + o.J12 * C[5]) + o.J12 * (o.J11 * C[7] + o.J12 * C[8]);
  o.a = a + eps2d;
  o.b = b;
  o.c = c + eps2d;
  o.det = fmax(o.a * o.c - o.b * o.b, 1e-10f);
  return o;
}
