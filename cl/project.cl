// Projection of 3D Gaussians to the image (gsplat's fully fused pinhole projection) and its VJP; the
// per-Gaussian math is in projection_math.cl. Host side: lib/render/project.cpp. Both kernels: one
// work-item per Gaussian.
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
  const uint g = get_global_id(0);
  if (g >= n) return;
  const Projected o = project_one(vload3(g, means), vload4(g, quats), vload3(g, log_scales), viewmat, intrin,
                                  width, height, eps2d);
  vstore2(projected_mean(o, intrin), g, means2d);
  depths[g] = o.p.z;
  vstore3(projected_conic(o), g, conics);
  vstore2(visible_radii(o, intrin, width, height, near_plane, far_plane), g, radii);
  opacities[g] = 1.f / (1.f + GSS_EXP(-opacity_logits[g]));
}

// project_fwd's outputs from projections the cull already computed (store_projection records, one per
// Gaussian, in the same order): the same bits without computing them again. One work-item per Gaussian.
__kernel void project_unpack(const __global float* packed,          // [N, 8] store_projection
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
