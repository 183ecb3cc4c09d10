// Projection of 3D Gaussians to the image (gsplat's fully fused pinhole projection):
// covariance from the normalized quaternion and exp(log-scale), EWA splatting with the Jacobian's x/z, y/z
// clamped to the frustum widened by 30%, eps2d dilation, near/far culling, conic and per-axis radius.
// Both kernels: one work-item per Gaussian.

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

// The culling rule of a window = (x0, y0, x1, y1): non-zero radii and a radius box that meets it, strict
// inequalities as in visible_radii (window_clip in window.cl applies the same rule).
inline bool box_meets_window(float2 m, int2 r, int4 window) {
  return r.x > 0 && m.x + r.x > window.x && m.x - r.x < window.z && m.y + r.y > window.y && m.y - r.y < window.w;
}

__kernel void project_fwd(const __global float* means,           // [N, 3]
                          const __global float* quats,           // [N, 4] (w, x, y, z), unnormalized
                          const __global float* log_scales,      // [N, 3]
                          const __global float* opacity_logits,  // [N]
                          const uint n, const float16 viewmat,   // world-to-camera, row-major
                          const float4 intrin,                   // (fx, fy, cx, cy)
                          const int width, const int height, const float eps2d, const float near_plane,
                          const float far_plane,
                          __global float* means2d,    // [N, 2]
                          __global float* depths,     // [N]
                          __global float* conics,     // [N, 3]
                          __global int* radii,        // [N, 2], (0, 0) = culled
                          __global float* opacities)  // [N] sigmoid(logit)
{
  const uint g = get_global_id(0);
  if (g >= n) return;
  const Projected o = project_one(vload3(g, means), vload4(g, quats), vload3(g, log_scales), viewmat, intrin,
                                  width, height, eps2d);
  const float inv_det = 1.f / o.det;
  const float3 conic = (float3)(o.cov2d.z * inv_det, -o.cov2d.y * inv_det, o.cov2d.x * inv_det);
  vstore2(projected_mean(o, intrin), g, means2d);
  depths[g] = o.p.z;
  vstore3(conic, g, conics);
  vstore2(visible_radii(o, intrin, width, height, near_plane, far_plane), g, radii);
  opacities[g] = 1.f / (1.f + GSS_EXP(-opacity_logits[g]));
}

// Visibility only (device-side culling for the offloaded modes): flags[g] = 1 exactly where project_fwd
// gives non-zero radii, from the geometry alone, and (rendering a view in parts) where the radius box also
// meets window = (x0, y0, x1, y1), the rule of window_clip (window.cl). One work-item per Gaussian.
__kernel void project_visible(const __global float* means,       // [N, 3]
                              const __global float* quats,       // [N, 4]
                              const __global float* log_scales,  // [N, 3]
                              const uint n, const float16 viewmat, const float4 intrin, const int width,
                              const int height, const float eps2d, const float near_plane, const float far_plane,
                              const int4 window,
                              __global uint* flags)              // [N]
{
  const uint g = get_global_id(0);
  if (g >= n) return;
  const Projected o = project_one(vload3(g, means), vload4(g, quats), vload3(g, log_scales), viewmat, intrin,
                                  width, height, eps2d);
  const int2 r = visible_radii(o, intrin, width, height, near_plane, far_plane);
  flags[g] = box_meets_window(projected_mean(o, intrin), r, window) ? 1u : 0u;
}

// Balance-aware image splitting (train/image_split.cpp) in one pass: the region `outer` (its halo window)
// is cut at tile line k = 1..lines-1, pixel lo + k * tile along `axis` (0: x, 1: y). Cut k's first half
// sees the window `outer` ending at min(cut + tile, outer's end), its second half the window starting at
// cut - tile. A Gaussian is in the first window from some k on and in the second up to some k (the windows
// only grow, resp. shrink, with k), so it counts once, at its first k, in first_cut and once, at its last
// k, in last_cut: prefix and suffix sums on the host are the two halves' count_visible for every cut. The
// k from the formula is only a start: it is moved until box_meets_window itself holds at k and not at the
// next k down (first) or up (last), so float rounding cannot change a count.
inline int4 with_extent(int4 window, int axis, int start, int end) {
  if (axis == 0) {
    window.x = start;
    window.z = end;
  } else {
    window.y = start;
    window.w = end;
  }
  return window;
}
inline bool in_first_half(float2 m, int2 r, int4 outer, int axis, int lo, int tile, int k) {
  const int end = min(lo + (k + 1) * tile, axis == 0 ? outer.z : outer.w);
  return box_meets_window(m, r, with_extent(outer, axis, axis == 0 ? outer.x : outer.y, end));
}
inline bool in_second_half(float2 m, int2 r, int4 outer, int axis, int lo, int tile, int k) {
  return box_meets_window(m, r, with_extent(outer, axis, lo + (k - 1) * tile, axis == 0 ? outer.z : outer.w));
}

__kernel void split_counts(const __global float* means,       // [N, 3]
                           const __global float* quats,       // [N, 4]
                           const __global float* log_scales,  // [N, 3]
                           const uint n, const float16 viewmat, const float4 intrin, const int width,
                           const int height, const float eps2d, const float near_plane, const float far_plane,
                           const int4 outer,  // the region's halo window (x0, y0, x1, y1)
                           const int axis, const int lo, const int tile, const int lines,
                           __global uint* first_cut,  // [lines] in/out: Gaussians entering the first half's window at k
                           __global uint* last_cut)   // [lines] in/out: Gaussians last in the second half's window at k
{
  const uint g = get_global_id(0);
  if (g >= n) return;
  const Projected o = project_one(vload3(g, means), vload4(g, quats), vload3(g, log_scales), viewmat, intrin,
                                  width, height, eps2d);
  const int2 r = visible_radii(o, intrin, width, height, near_plane, far_plane);
  const float2 m = projected_mean(o, intrin);
  const float along = axis == 0 ? m.x : m.y, reach = (float)(axis == 0 ? r.x : r.y);
  const float top = (float)(lines - 1);
  if (in_first_half(m, r, outer, axis, lo, tile, lines - 1)) {  // else no cut's first half sees it
    // The box's near edge lies before lo + (k + 1) tile.
    int k = (int)clamp(floor((along - reach - (float)lo) / (float)tile), 1.f, top);
    while (k > 1 && in_first_half(m, r, outer, axis, lo, tile, k - 1)) --k;
    while (!in_first_half(m, r, outer, axis, lo, tile, k)) ++k;
    atomic_inc(&first_cut[k]);
  }
  if (in_second_half(m, r, outer, axis, lo, tile, 1)) {  // else no cut's second half sees it
    // The box's far edge lies after lo + (k - 1) tile.
    int k = (int)clamp(ceil((along + reach - (float)lo) / (float)tile), 1.f, top);
    while (k < lines - 1 && in_second_half(m, r, outer, axis, lo, tile, k + 1)) ++k;
    while (!in_second_half(m, r, outer, axis, lo, tile, k)) --k;
    atomic_inc(&last_cut[k]);
  }
}

// VJP of project_fwd. Cotangents come per Gaussian (culled Gaussians get zero gradients); results are
// written (not accumulated) to v_means, v_quats, v_log_scales, v_opacity_logits.
__kernel void project_bwd(const __global float* means,  // [N, 3]
                          const __global float* quats,  // [N, 4]
                          const __global float* log_scales,  // [N, 3]
                          const __global float* opacities,   // [N] forward output
                          const __global int* radii,         // [N, 2] forward output
                          const uint n, const float16 viewmat, const float4 intrin, const int width,
                          const int height, const float eps2d,
                          const __global float* v_means2d,    // [N, 2]
                          const __global float* v_conics,     // [N, 3]
                          const __global float* v_depths,     // [N] or null
                          const __global float* v_opacities,  // [N] or null
                          __global float* v_means,            // [N, 3]
                          __global float* v_quats,            // [N, 4]
                          __global float* v_log_scales,       // [N, 3]
                          __global float* v_opacity_logits)   // [N]
{
  const uint g = get_global_id(0);
  if (g >= n) return;
  if (radii[2 * g] == 0 && radii[2 * g + 1] == 0) {
    vstore3((float3)(0.f), g, v_means);
    vstore4((float4)(0.f), g, v_quats);
    vstore3((float3)(0.f), g, v_log_scales);
    v_opacity_logits[g] = 0.f;
    return;
  }
  const Projected o = project_one(vload3(g, means), vload4(g, quats), vload3(g, log_scales), viewmat, intrin,
                                  width, height, eps2d);
  const float fx = intrin.x, fy = intrin.y;
  const float z = o.p.z, rz = 1.f / z, rz2 = rz * rz;

  // conic = (c, -b, a) / det  ->  gradient on the dilated covariance entries (b counted once)
  const float3 vc = vload3(g, v_conics);
  const float A = o.cov2d.x, B = o.cov2d.y, Cc = o.cov2d.z, d = o.det, id2 = 1.f / (d * d);
  const float ddet_scale = (A * Cc - B * B) > 1e-10f ? 1.f : 0.f;  // det clamp passes no gradient
  const float v_det = -(vc.x * Cc - vc.y * B + vc.z * A) * id2 * ddet_scale;
  const float v_a = vc.z / d + v_det * Cc;
  const float v_b = -vc.y / d + v_det * (-2.f * B);
  const float v_c = vc.x / d + v_det * A;
  // Symmetric gradient G on cov2d = J C J^T: G = [[v_a, v_b/2], [v_b/2, v_c]]
  const float G00 = v_a, G01 = 0.5f * v_b, G11 = v_c;
  const float* C = o.cov_cam.m;
  // v_C = J^T G J (3x3, symmetric)
  const float Jr0[3] = {o.J00, 0.f, o.J02}, Jr1[3] = {0.f, o.J11, o.J12};
  mat3 v_C;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      v_C.m[3 * i + j] = Jr0[i] * (G00 * Jr0[j] + G01 * Jr1[j]) + Jr1[i] * (G01 * Jr0[j] + G11 * Jr1[j]);
  // v_J = 2 G J C (2x3); only the 4 non-zero entries of J matter
  float JC0[3], JC1[3];
  for (int j = 0; j < 3; ++j) {
    JC0[j] = o.J00 * C[j] + o.J02 * C[6 + j];
    JC1[j] = o.J11 * C[3 + j] + o.J12 * C[6 + j];
  }
  const float vJ00 = 2.f * (G00 * JC0[0] + G01 * JC1[0]);
  const float vJ02 = 2.f * (G00 * JC0[2] + G01 * JC1[2]);
  const float vJ11 = 2.f * (G01 * JC0[1] + G11 * JC1[1]);
  const float vJ12 = 2.f * (G01 * JC0[2] + G11 * JC1[2]);

  float3 v_p = (float3)(0.f);
  // J00 = fx/z, J11 = fy/z, J02 = -fx tx/z^2, J12 = -fy ty/z^2
  v_p.z += -fx * rz2 * vJ00 - fy * rz2 * vJ11 + 2.f * fx * o.tx * rz2 * rz * vJ02 + 2.f * fy * o.ty * rz2 * rz * vJ12;
  const float v_tx = -fx * rz2 * vJ02, v_ty = -fy * rz2 * vJ12;
  if (o.clamped_x) v_p.z += v_tx * o.lim_x; else v_p.x += v_tx;
  if (o.clamped_y) v_p.z += v_ty * o.lim_y; else v_p.y += v_ty;
  // means2d = (fx x/z + cx, fy y/z + cy), depth = z
  const float2 vm = vload2(g, v_means2d);
  v_p.x += fx * rz * vm.x;
  v_p.y += fy * rz * vm.y;
  v_p.z += -fx * o.p.x * rz2 * vm.x - fy * o.p.y * rz2 * vm.y;
  if (v_depths) v_p.z += v_depths[g];

  const mat3 Rv = view_rotation(viewmat);
  vstore3(mat3_apply_transposed(Rv, v_p), g, v_means);

  // C = Rv Sigma Rv^T  ->  v_Sigma = Rv^T v_C Rv;  Sigma = M M^T, M = R S  ->  v_M = 2 v_Sigma M
  const mat3 v_Sigma = mat3_mul(mat3_mul(mat3_transpose(Rv), v_C), Rv);
  mat3 M = o.R;
  for (int i = 0; i < 3; ++i) {
    M.m[3 * i] *= o.s.x;
    M.m[3 * i + 1] *= o.s.y;
    M.m[3 * i + 2] *= o.s.z;
  }
  mat3 v_M = mat3_mul(v_Sigma, M);
  for (int i = 0; i < 9; ++i) v_M.m[i] *= 2.f;
  // M[i][j] = R[i][j] s_j
  mat3 v_R;
  float3 v_s = (float3)(0.f);
  for (int i = 0; i < 3; ++i) {
    v_R.m[3 * i] = v_M.m[3 * i] * o.s.x;
    v_R.m[3 * i + 1] = v_M.m[3 * i + 1] * o.s.y;
    v_R.m[3 * i + 2] = v_M.m[3 * i + 2] * o.s.z;
    v_s.x += o.R.m[3 * i] * v_M.m[3 * i];
    v_s.y += o.R.m[3 * i + 1] * v_M.m[3 * i + 1];
    v_s.z += o.R.m[3 * i + 2] * v_M.m[3 * i + 2];
  }
  vstore3(v_s * o.s, g, v_log_scales);
  const float4 v_qn = quat_to_rotmat_vjp(o.qn, v_R);
  vstore4(normalize_quat_vjp(o.qn, o.inv_qnorm, o.qclamped, v_qn), g, v_quats);
  const float op = opacities[g];
  v_opacity_logits[g] = v_opacities ? v_opacities[g] * op * (1.f - op) : 0.f;
}

// The exact test of the indexed cull (lib/render/cull_index.cpp): project_visible's rule, run only on the
// Gaussians of the cells whose conservative bounds meet the view (cl/cull.cl cull_cells). Work-item
// i * cell_size + k tests slot k of candidate cell cells[i], i.e. Gaussian perm[cells[i] * cell_size + k];
// a visible one sets its bit in `bits` (bit g % 32 of word g / 32), so the ids come out ascending later
// whatever order the cells are tested in.
__kernel void cull_exact(const __global float* means,       // [N, 3]
                         const __global float* quats,       // [N, 4]
                         const __global float* log_scales,  // [N, 3]
                         const uint n, const float16 viewmat, const float4 intrin, const int width,
                         const int height, const float eps2d, const float near_plane, const float far_plane,
                         const int4 window,
                         const __global uint* perm,   // [N] the index's Morton order
                         const __global uint* cells,  // [candidates] cells meeting the view
                         const uint candidates, const uint cell_size,
                         const __global float4* bounds,  // [cells, 2] cl/cull.cl cull_refit
                         const float4 centre, const float16 sides_a, const float16 sides_b,
                         const float16 sides_c,       // the view's sides (cull_cells)
                         __global uint* bits)         // [ceil(N / 32)] in/out, zero before
{
  const uint i = get_global_id(0);
  if (i >= candidates * cell_size) return;
  const uint cell = cells[i / cell_size];
  const uint slot = cell * cell_size + i % cell_size;
  if (slot >= n) return;
  const uint g = perm[slot];
  // First the cell test with this Gaussian's mean as the box (S bounds its scale too): cheaper than the
  // projection and, by the same argument, never false for a Gaussian the projection keeps. Not in a cell
  // that passes every view (its S need not bound its scales, its means may be huge).
  const float3 mean = vload3(g, means);
  const float S = cull_scale(bounds[2 * cell].w);
  const float3 dc = mean - centre.xyz, h = (float3)(0.f);
  const float3 am = fabs(mean) + fabs(centre.xyz) + fabs(dc);
  const float mag = am.x + am.y + am.z;
  if (!(bounds[2 * cell + 1].w > 0.5f) && !(side_meets(sides_a.lo, dc, h, mag, S) && side_meets(sides_a.hi, dc, h, mag, S) &&
        side_meets(sides_b.lo, dc, h, mag, S) && side_meets(sides_b.hi, dc, h, mag, S) &&
        side_meets(sides_c.lo, dc, h, mag, S) && side_meets(sides_c.hi, dc, h, mag, S)))
    return;
  const Projected o = project_one(mean, vload4(g, quats), vload3(g, log_scales), viewmat, intrin, width, height,
                                  eps2d);
  const int2 r = visible_radii(o, intrin, width, height, near_plane, far_plane);
  if (box_meets_window(projected_mean(o, intrin), r, window)) atomic_or(&bits[g >> 5], 1u << (g & 31u));
}
