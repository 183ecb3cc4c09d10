// A developer tool's kernel, not part of the training pipeline: the world-frame 3D covariance
// R S S^T R^T of each Gaussian, for the golden checks (gsscale-golden; the projection kernels compute it on
// the fly). One work-item per Gaussian.
__kernel void covariance_fwd(const __global float* quats,       // [N, 4]
                             const __global float* log_scales,  // [N, 3]
                             const uint n,
                             __global float* covars)            // [N, 3, 3]
{
  const uint g = get_global_id(0);
  if (g >= n) return;
  const float4 q = vload4(g, quats);
  const quat raw = {q.x, q.y, q.z, q.w};  // one lane: the program is built without GSS_LANES
  float inv_norm, norm;
  const mat3 R = quat_to_rotmat(normalize_quat(raw, &inv_norm, &norm));
  const float3 s = GSS_EXP(vload3(g, log_scales));
  mat3 M = R;
  for (int i = 0; i < 3; ++i) {
    M.m[3 * i] *= s.x;
    M.m[3 * i + 1] *= s.y;
    M.m[3 * i + 2] *= s.z;
  }
  const mat3 cov = mat3_mul(M, mat3_transpose(M));
  for (int i = 0; i < 9; ++i) covars[(size_t)g * 9 + i] = cov.m[i];
}
