// The projection's per-Gaussian math, shared by every kernel that decides what a camera sees: project_fwd
// and project_bwd (project.cl), project_visible (gather.cl), split_counts (image_split.cl) and cull_exact
// (cull.cl) all include it, so the rule that keeps a Gaussian is written once. No kernels. Everything is
// on lanes (cl/lanes.cl): one Gaussian per lane, the same operations whatever the width.
// gsplat's fully fused pinhole projection: covariance from the normalized quaternion and exp(log-scale),
// EWA splatting with the Jacobian's x/z, y/z clamped to the frustum widened by 30%, eps2d dilation,
// near/far culling, conic and per-axis radius.

typedef struct {
  lanef px, py, pz;  // camera-space mean
  quat qn;           // normalized quaternion
  lanef inv_qnorm;
  lanei qclamped;    // the norm was below 1e-12 (F.normalize's clamp)
  lanef sx, sy, sz;  // exp(log-scale)
  mat3 R;            // rotation of qn
  mat3 cov_cam;      // Rv Sigma Rv^T
  lanef tx, ty;      // clamped camera-space x, y used by the Jacobian (as x/z, y/z times z)
  lanei clamped_x, clamped_y;
  lanef lim_x, lim_y;  // the limit hit, signed, where clamped
  lanef J00, J02, J11, J12;
  lanef a, b, c;  // dilated 2D covariance [[a, b], [b, c]]
  lanef det;
} Projected;

// The view's rotation, the same in every lane.
LANES_INLINE mat3 view_rotation(float16 v) {
  mat3 r;
  r.m[0] = v.s0; r.m[1] = v.s1; r.m[2] = v.s2;
  r.m[3] = v.s4; r.m[4] = v.s5; r.m[5] = v.s6;
  r.m[6] = v.s8; r.m[7] = v.s9; r.m[8] = v.sa;
  return r;
}

// Error-free transforms (Ogita, Rump, Oishi 2005): a * b = p + e and a + b = s + e exactly in float.
LANES_INLINE lanef two_prod(lanef a, lanef b, lanef* e) {
  const lanef p = a * b;
  *e = fma(a, b, -p);
  return p;
}
LANES_INLINE lanef two_sum(lanef a, lanef b, lanef* e) {
  const lanef s = a + b, bb = s - a;
  *e = (a - (s - bb)) + (b - bb);
  return s;
}

// r . m + t as if computed in twice the precision, then rounded (Dot2), r and t the view's. A world
// position far from the origin (say 1e5) makes r . m and t large and nearly opposite: in plain float their
// sum keeps only the absolute error of ~1e5 * 2^-24 = 0.006 of each term, far above the Gaussian's size.
// Compensated, the camera-space coordinate is accurate to its own rounding. (-cl-fast-relaxed-math may
// reassociate this away; fast-math builds accept the plain error.)
LANES_INLINE lanef dot3_plus(float3 r, lanef mx, lanef my, lanef mz, float t) {
  lanef pe, qe;
  lanef p = two_prod((lanef)(r.x), mx, &pe);
  lanef s = p, c = pe;
  p = two_prod((lanef)(r.y), my, &pe);
  lanef q = two_sum(s, p, &qe);
  s = q;
  c += qe + pe;
  p = two_prod((lanef)(r.z), mz, &pe);
  q = two_sum(s, p, &qe);
  s = q;
  c += qe + pe;
  q = two_sum(s, (lanef)(t), &qe);
  return q + (c + qe);
}

// The Gaussians' rows as the projection reads them.
typedef struct {
  lanef mx, my, mz;
  quat q;  // unnormalized
  lanef lsx, lsy, lsz;
} GaussianLanes;

// Rows g0 .. g0 + GSS_LANES - 1 (cl/lanes.cl load_rows).
LANES_INLINE GaussianLanes load_gaussians(const __global float* means, const __global float* quats,
                                          const __global float* log_scales, uint g0, uint n) {
  GaussianLanes r;
  load_rows3(means, g0, n, &r.mx, &r.my, &r.mz);
  load_rows4(quats, g0, n, &r.q.w, &r.q.x, &r.q.y, &r.q.z);
  load_rows3(log_scales, g0, n, &r.lsx, &r.lsy, &r.lsz);
  return r;
}

LANES_INLINE Projected project_lanes(GaussianLanes gs, float16 viewmat, float4 intrin, int width, int height,
                                     float eps2d) {
  Projected o;
  const mat3 Rv = view_rotation(viewmat);
  o.px = dot3_plus(viewmat.s012, gs.mx, gs.my, gs.mz, viewmat.s3);
  o.py = dot3_plus(viewmat.s456, gs.mx, gs.my, gs.mz, viewmat.s7);
  o.pz = dot3_plus(viewmat.s89a, gs.mx, gs.my, gs.mz, viewmat.sb);
  lanef qnorm;
  o.qn = normalize_quat(gs.q, &o.inv_qnorm, &qnorm);
  o.qclamped = qnorm < 1e-12f;
  o.sx = gs.lsx;
  o.sy = gs.lsy;
  o.sz = gs.lsz;
  exp3_lanes(&o.sx, &o.sy, &o.sz);
  o.R = quat_to_rotmat(o.qn);
  mat3 M = o.R;  // M = R S
  for (int i = 0; i < 3; ++i) {
    M.m[3 * i] *= o.sx;
    M.m[3 * i + 1] *= o.sy;
    M.m[3 * i + 2] *= o.sz;
  }
  const mat3 cov = mat3_mul(M, mat3_transpose(M));
  o.cov_cam = mat3_mul(mat3_mul(Rv, cov), mat3_transpose(Rv));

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
  // cov2d = J C J^T with J = [[J00, 0, J02], [0, J11, J12]]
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

LANES_INLINE void projected_mean(const Projected* o, float4 intrin, lanef* x, lanef* y) {
  const lanef rz = 1.f / o->pz;
  *x = intrin.x * o->px * rz + intrin.z;
  *y = intrin.y * o->py * rz + intrin.w;
}

// Per-axis radius ceil(3.33 sigma), or (0, 0) outside the near/far range or when the radius box misses
// the image (gsplat's rule, strict inequalities).
LANES_INLINE void visible_radii(const Projected* o, float4 intrin, int width, int height, float near_plane,
                                float far_plane, lanei* rx, lanei* ry) {
  lanef mx, my;
  projected_mean(o, intrin, &mx, &my);
  const lanef ex = ceil(3.33f * sqrt(o->a)), ey = ceil(3.33f * sqrt(o->c));
  const lanei visible = o->pz > near_plane && o->pz < far_plane && mx + ex > 0.f && mx - ex < (float)width &&
                        my + ey > 0.f && my - ey < (float)height;
  *rx = select((lanei)(0), convert_lanei(ex), visible);
  *ry = select((lanei)(0), convert_lanei(ey), visible);
}

// What the culling rules read: the projected mean and the radii (visible_radii).
LANES_INLINE void screen_box(const Projected* o, float4 intrin, int width, int height, float near_plane,
                             float far_plane, lanef* mx, lanef* my, lanei* rx, lanei* ry) {
  projected_mean(o, intrin, mx, my);
  visible_radii(o, intrin, width, height, near_plane, far_plane, rx, ry);
}

// The conic (inverse of the dilated 2D covariance) as project_fwd stores it.
LANES_INLINE void projected_conic(const Projected* o, lanef* a, lanef* b, lanef* c) {
  const lanef inv_det = 1.f / o->det;
  *a = o->c * inv_det;
  *b = -o->b * inv_det;
  *c = o->a * inv_det;
}

// The culling rule of a window = (x0, y0, x1, y1): non-zero radii and a radius box that meets it, strict
// inequalities as in visible_radii (window_clip in window.cl applies the same rule).
LANES_INLINE lanei box_meets_window(lanef mx, lanef my, lanei rx, lanei ry, int4 window) {
  const lanef fx = convert_lanef(rx), fy = convert_lanef(ry);
  return rx > 0 && mx + fx > (float)window.x && mx - fx < (float)window.z && my + fy > (float)window.y &&
         my - fy < (float)window.w;
}

// Lane k's projection packed in 8 floats at row i0 + k of `out`, for the lanes where `keep` (cull_exact
// keeps them for project_unpack): mean2d x, y, depth, conic a, b, c, radii x, y (int bits).
LANES_INLINE void store_projections(const Projected* o, float4 intrin, lanei rx, lanei ry, const int* keep, uint i0,
                                    __global float* out) {
  float rec[8][GSS_LANES];
  lanef mx, my, ca, cb, cc;
  projected_mean(o, intrin, &mx, &my);
  projected_conic(o, &ca, &cb, &cc);
  LANES_TO(mx, rec[0]);
  LANES_TO(my, rec[1]);
  LANES_TO(o->pz, rec[2]);
  LANES_TO(ca, rec[3]);
  LANES_TO(cb, rec[4]);
  LANES_TO(cc, rec[5]);
  LANES_TO(as_lanef(rx), rec[6]);
  LANES_TO(as_lanef(ry), rec[7]);
  for (int k = 0; k < GSS_LANES; ++k)
    if (keep[k])
      vstore8((float8)(rec[0][k], rec[1][k], rec[2][k], rec[3][k], rec[4][k], rec[5][k], rec[6][k], rec[7][k]), i0 + k,
              out);
}
