// Projection of 3D Gaussians to the image (gsplat's fully fused pinhole projection) and its VJP; the
// per-Gaussian math is in projection_math.cl. Host side: lib/render/project.cpp. project_fwd and project_bwd:
// one work-item per GSS_LANES consecutive Gaussians (cl/lanes.cl).
#include "projection_math.cl"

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
  const uint g = get_global_id(0) * GSS_LANES;
  if (g >= n) return;
  const GaussianLanes gs = load_gaussians(means, quats, log_scales, g, n);
  const Projected o = project_lanes(gs, viewmat, intrin, width, height, eps2d);
  lanef mx, my, ca, cb, cc;
  projected_mean(&o, intrin, &mx, &my);
  store_rows2(mx, my, g, n, means2d);
  store_rows1(o.pz, g, n, depths);
  projected_conic(&o, &ca, &cb, &cc);
  store_rows3(ca, cb, cc, g, n, conics);
  lanei rx, ry;
  visible_radii(&o, intrin, width, height, near_plane, far_plane, &rx, &ry);
  store_rows2(as_lanef(rx), as_lanef(ry), g, n, (__global float*)radii);
  // project_unpack's scalar sigmoid: the same bits
  store_rows1(1.f / (1.f + scalar_exp_lanes(-load_rows1(opacity_logits, g, n))), g, n, opacities);
}

// project_fwd's outputs from projections the cull already computed (store_projections records, one per
// Gaussian, in the same order): the same bits without computing them again. One work-item per Gaussian.
__kernel void project_unpack(const __global float* packed,          // [N, 8] store_projections
                             const __global float* opacity_logits,  // [N]
                             const uint n,
                             __global float* means2d,    // [N, 2]
                             __global float* depths,     // [N]
                             __global float* conics,     // [N, 3]
                             __global int* radii,        // [N, 2]
                             __global float* opacities)  // [N] sigmoid(logit)
{
  const uint g = get_global_id(0);
  if (g >= n) return;
  const float8 r = vload8(g, packed);
  vstore2(r.s01, g, means2d);
  depths[g] = r.s2;
  vstore3(r.s345, g, conics);
  vstore2((int2)(as_int(r.s6), as_int(r.s7)), g, radii);
  opacities[g] = 1.f / (1.f + GSS_EXP(-opacity_logits[g]));
}

// VJP of project_fwd. Cotangents come per Gaussian (culled Gaussians get zero gradients); results are
// written (not accumulated) to v_means, v_quats, v_log_scales, v_opacity_logits. One work-item per
// GSS_LANES consecutive Gaussians (cl/lanes.cl).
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
  const uint g = get_global_id(0) * GSS_LANES;
  if (g >= n) return;
  lanef rx, ry;
  load_rows2((const __global float*)radii, g, n, &rx, &ry);
  const lanei culled = as_lanei(rx) == 0 && as_lanei(ry) == 0;
  if (LANE_ALL(culled)) {
    store_rows3(LANE_ZERO, LANE_ZERO, LANE_ZERO, g, n, v_means);
    store_rows4(LANE_ZERO, LANE_ZERO, LANE_ZERO, LANE_ZERO, g, n, v_quats);
    store_rows3(LANE_ZERO, LANE_ZERO, LANE_ZERO, g, n, v_log_scales);
    store_rows1(LANE_ZERO, g, n, v_opacity_logits);
    return;
  }
  const GaussianLanes gs = load_gaussians(means, quats, log_scales, g, n);
  const Projected o = project_lanes(gs, viewmat, intrin, width, height, eps2d);
  const float fx = intrin.x, fy = intrin.y;
  const lanef z = o.pz, rz = 1.f / z, rz2 = rz * rz;

  // conic = (c, -b, a) / det  ->  gradient on the dilated covariance entries (b counted once)
  lanef vcx, vcy, vcz;
  load_rows3(v_conics, g, n, &vcx, &vcy, &vcz);
  const lanef A = o.a, B = o.b, Cc = o.c, d = o.det, id2 = 1.f / (d * d);
  const lanef ddet_scale = select((lanef)(0.f), (lanef)(1.f), (A * Cc - B * B) > 1e-10f);  // det clamp: no gradient
  const lanef v_det = -(vcx * Cc - vcy * B + vcz * A) * id2 * ddet_scale;
  const lanef v_a = vcz / d + v_det * Cc;
  const lanef v_b = -vcy / d + v_det * (-2.f * B);
  const lanef v_c = vcx / d + v_det * A;
  // Symmetric gradient G on cov2d = J C J^T: G = [[v_a, v_b/2], [v_b/2, v_c]]
  const lanef G00 = v_a, G01 = 0.5f * v_b, G11 = v_c;
  const lanef* C = o.cov_cam.m;
  // v_C = J^T G J (3x3, symmetric)
  const lanef Jr0[3] = {o.J00, LANE_ZERO, o.J02}, Jr1[3] = {LANE_ZERO, o.J11, o.J12};
  mat3 v_C;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      v_C.m[3 * i + j] = Jr0[i] * (G00 * Jr0[j] + G01 * Jr1[j]) + Jr1[i] * (G01 * Jr0[j] + G11 * Jr1[j]);
  // v_J = 2 G J C (2x3); only the 4 non-zero entries of J matter
  lanef JC0[3], JC1[3];
  for (int j = 0; j < 3; ++j) {
    JC0[j] = o.J00 * C[j] + o.J02 * C[6 + j];
    JC1[j] = o.J11 * C[3 + j] + o.J12 * C[6 + j];
  }
  const lanef vJ00 = 2.f * (G00 * JC0[0] + G01 * JC1[0]);
  const lanef vJ02 = 2.f * (G00 * JC0[2] + G01 * JC1[2]);
  const lanef vJ11 = 2.f * (G01 * JC0[1] + G11 * JC1[1]);
  const lanef vJ12 = 2.f * (G01 * JC0[2] + G11 * JC1[2]);

  lanef v_px = LANE_ZERO, v_py = LANE_ZERO, v_pz = LANE_ZERO;
  // J00 = fx/z, J11 = fy/z, J02 = -fx tx/z^2, J12 = -fy ty/z^2
  v_pz += -fx * rz2 * vJ00 - fy * rz2 * vJ11 + 2.f * fx * o.tx * rz2 * rz * vJ02 + 2.f * fy * o.ty * rz2 * rz * vJ12;
  const lanef v_tx = -fx * rz2 * vJ02, v_ty = -fy * rz2 * vJ12;
  v_pz = select(v_pz, v_pz + v_tx * o.lim_x, o.clamped_x);
  v_px = select(v_px + v_tx, v_px, o.clamped_x);
  v_pz = select(v_pz, v_pz + v_ty * o.lim_y, o.clamped_y);
  v_py = select(v_py + v_ty, v_py, o.clamped_y);
  // means2d = (fx x/z + cx, fy y/z + cy), depth = z
  lanef vmx, vmy;
  load_rows2(v_means2d, g, n, &vmx, &vmy);
  v_px += fx * rz * vmx;
  v_py += fy * rz * vmy;
  v_pz += -fx * o.px * rz2 * vmx - fy * o.py * rz2 * vmy;
  if (v_depths) v_pz += load_rows1(v_depths, g, n);

  // v_means = Rv^T v_p
  const mat3 Rv = view_rotation(viewmat);
  const lanef* R = Rv.m;
  const lanef vmean_x = R[0] * v_px + R[3] * v_py + R[6] * v_pz;
  const lanef vmean_y = R[1] * v_px + R[4] * v_py + R[7] * v_pz;
  const lanef vmean_z = R[2] * v_px + R[5] * v_py + R[8] * v_pz;
  store_rows3(select(vmean_x, LANE_ZERO, culled), select(vmean_y, LANE_ZERO, culled),
              select(vmean_z, LANE_ZERO, culled), g, n, v_means);

  // C = Rv Sigma Rv^T  ->  v_Sigma = Rv^T v_C Rv;  Sigma = M M^T, M = R S  ->  v_M = 2 v_Sigma M
  const mat3 v_Sigma = mat3_mul(mat3_mul(mat3_transpose(Rv), v_C), Rv);
  mat3 M = o.R;
  for (int i = 0; i < 3; ++i) {
    M.m[3 * i] *= o.sx;
    M.m[3 * i + 1] *= o.sy;
    M.m[3 * i + 2] *= o.sz;
  }
  mat3 v_M = mat3_mul(v_Sigma, M);
  for (int i = 0; i < 9; ++i) v_M.m[i] *= 2.f;
  // M[i][j] = R[i][j] s_j
  mat3 v_R;
  lanef v_sx = LANE_ZERO, v_sy = LANE_ZERO, v_sz = LANE_ZERO;
  for (int i = 0; i < 3; ++i) {
    v_R.m[3 * i] = v_M.m[3 * i] * o.sx;
    v_R.m[3 * i + 1] = v_M.m[3 * i + 1] * o.sy;
    v_R.m[3 * i + 2] = v_M.m[3 * i + 2] * o.sz;
    v_sx += o.R.m[3 * i] * v_M.m[3 * i];
    v_sy += o.R.m[3 * i + 1] * v_M.m[3 * i + 1];
    v_sz += o.R.m[3 * i + 2] * v_M.m[3 * i + 2];
  }
  store_rows3(select(v_sx * o.sx, LANE_ZERO, culled), select(v_sy * o.sy, LANE_ZERO, culled),
              select(v_sz * o.sz, LANE_ZERO, culled), g, n, v_log_scales);
  const quat v_q = normalize_quat_vjp(o.qn, o.inv_qnorm, o.qclamped, quat_to_rotmat_vjp(o.qn, v_R));
  store_rows4(select(v_q.w, LANE_ZERO, culled), select(v_q.x, LANE_ZERO, culled), select(v_q.y, LANE_ZERO, culled),
              select(v_q.z, LANE_ZERO, culled), g, n, v_quats);
  lanef v_logit = LANE_ZERO;
  if (v_opacities) {
    const lanef op = load_rows1(opacities, g, n);
    v_logit = load_rows1(v_opacities, g, n) * op * (1.f - op);
  }
  store_rows1(select(v_logit, LANE_ZERO, culled), g, n, v_opacity_logits);
}
