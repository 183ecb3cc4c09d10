// View-dependent colour from spherical harmonics (degree 0..3, the real basis in gsplat's/Sloan's
// ordering and constants): color = max(SH(normalize(mean - campos)) + 0.5, 0).
// Both kernels: one work-item per Gaussian. Coefficients are [N, K, 3], coefficient-major then RGB.

#define SH_C0 0.28209479177387814f
#define SH_C1 0.4886025119029199f
#define SH_C2A 0.5462742152960395f
#define SH_C2B 1.092548430592079f
#define SH_C2C 0.9461746957575601f
#define SH_C2D 0.3153915652525201f
#define SH_C3A 0.5900435899266435f
#define SH_C3B 1.445305721320277f
#define SH_C3C 2.285228997322329f
#define SH_C3D 0.4570457994644658f
#define SH_C3E 1.865881662950577f
#define SH_C3F 1.119528997770346f

// The 16 basis values at unit direction (x, y, z); entries above the degree are left untouched.
inline void sh_basis(int degree, float x, float y, float z, float* b) {
  b[0] = SH_C0;
  if (degree < 1) return;
  b[1] = -SH_C1 * y;
  b[2] = SH_C1 * z;
  b[3] = -SH_C1 * x;
  if (degree < 2) return;
  const float z2 = z * z, c1 = x * x - y * y, s1 = 2.f * x * y;
  b[4] = SH_C2A * s1;
  b[5] = -SH_C2B * z * y;
  b[6] = SH_C2C * z2 - SH_C2D;
  b[7] = -SH_C2B * z * x;
  b[8] = SH_C2A * c1;
  if (degree < 3) return;
  const float c2 = x * c1 - y * s1, s2 = x * s1 + y * c1, tc = -SH_C3C * z2 + SH_C3D;
  b[9] = -SH_C3A * s2;
  b[10] = SH_C3B * z * s1;
  b[11] = tc * y;
  b[12] = z * (SH_C3E * z2 - SH_C3F);
  b[13] = tc * x;
  b[14] = SH_C3B * z * c1;
  b[15] = -SH_C3A * c2;
}

// Gradient on the unit direction of sum_k w[k] b_k(x, y, z).
inline float3 sh_basis_vjp(int degree, float x, float y, float z, const float* w) {
  float3 v = (float3)(0.f);
  if (degree < 1) return v;
  v += (float3)(-SH_C1 * w[3], -SH_C1 * w[1], SH_C1 * w[2]);
  if (degree < 2) return v;
  v.x += 2.f * SH_C2A * (y * w[4] + x * w[8]) - SH_C2B * z * w[7];
  v.y += 2.f * SH_C2A * (x * w[4] - y * w[8]) - SH_C2B * z * w[5];
  v.z += -SH_C2B * (y * w[5] + x * w[7]) + 2.f * SH_C2C * z * w[6];
  if (degree < 3) return v;
  const float z2 = z * z, tc = -SH_C3C * z2 + SH_C3D, dtc = -2.f * SH_C3C * z;
  v.x += -SH_C3A * (6.f * x * y) * w[9] + SH_C3B * 2.f * y * z * w[10] + tc * w[13] +
         SH_C3B * 2.f * x * z * w[14] - SH_C3A * (3.f * x * x - 3.f * y * y) * w[15];
  v.y += -SH_C3A * (3.f * x * x - 3.f * y * y) * w[9] + SH_C3B * 2.f * x * z * w[10] + tc * w[11] -
         SH_C3B * 2.f * y * z * w[14] + SH_C3A * 6.f * x * y * w[15];
  v.z += SH_C3B * 2.f * x * y * w[10] + dtc * y * w[11] + (3.f * SH_C3E * z2 - SH_C3F) * w[12] +
         dtc * x * w[13] + SH_C3B * (x * x - y * y) * w[14];
  return v;
}

__kernel void sh_fwd(const __global float* means,      // [N, 3]
                     const __global float* sh_coeffs,  // [N, K, 3]
                     const uint n, const int K, const int degree,
                     const float4 campos,              // camera centre (xyz)
                     __global float* colors)           // [N, 3]
{
  const uint g = get_global_id(0);
  if (g >= n) return;
  const float3 dir = vload3(g, means) - campos.xyz;
  const float len = sqrt(dot(dir, dir));
  const float3 u = len > 0.f ? dir / len : (float3)(0.f);
  float b[16];
  sh_basis(degree, u.x, u.y, u.z, b);
  const int used = (degree + 1) * (degree + 1);
  const __global float* c = sh_coeffs + (size_t)g * K * 3;
  float3 color = (float3)(0.5f);
  for (int k = 0; k < used; ++k) color += b[k] * vload3(k, c);
  vstore3(fmax(color, 0.f), g, colors);
}

// VJP of sh_fwd: writes v_sh_coeffs (zero above the degree) and adds the view-direction path to v_means.
__kernel void sh_bwd(const __global float* means,      // [N, 3]
                     const __global float* sh_coeffs,  // [N, K, 3]
                     const __global int* radii,        // [N, 2]: culled Gaussians get zero gradients
                     const uint n, const int K, const int degree, const float4 campos,
                     const __global float* v_colors,   // [N, 3]
                     __global float* v_sh_coeffs,      // [N, K, 3]
                     __global float* v_means)          // [N, 3] accumulated into
{
  const uint g = get_global_id(0);
  if (g >= n) return;
  __global float* vc = v_sh_coeffs + (size_t)g * K * 3;
  const bool culled = radii[2 * g] == 0 && radii[2 * g + 1] == 0;
  const float3 dir = vload3(g, means) - campos.xyz;
  const float len = sqrt(dot(dir, dir));
  const float3 u = len > 0.f ? dir / len : (float3)(0.f);
  float b[16];
  sh_basis(degree, u.x, u.y, u.z, b);
  const int used = culled ? 0 : (degree + 1) * (degree + 1);
  const __global float* c = sh_coeffs + (size_t)g * K * 3;
  float3 color = (float3)(0.5f);
  for (int k = 0; k < used; ++k) color += b[k] * vload3(k, c);
  // clamp_min(., 0) passes gradient only where the value was not clamped
  float3 v_color = culled ? (float3)(0.f) : vload3(g, v_colors);
  v_color = select(v_color, (float3)(0.f), color < 0.f);
  float w[16];
  for (int k = 0; k < K; ++k) {
    const float3 v = k < used ? b[k] * v_color : (float3)(0.f);
    vstore3(v, k, vc);
    if (k < 16) w[k] = k < used ? dot(vload3(k, c), v_color) : 0.f;
  }
  if (used <= 1 || len == 0.f) return;
  const float3 v_u = sh_basis_vjp(degree, u.x, u.y, u.z, w);
  const float3 v_dir = (v_u - dot(v_u, u) * u) / len;
  vstore3(vload3(g, v_means) + v_dir, g, v_means);
}
