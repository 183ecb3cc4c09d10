// Shared prelude of every gsscale program (the program cache prepends it to each stage's source).
// Small math helpers as f / f_vjp pairs; 3x3 matrices are row-major float arrays.
#define GSS_TILE 16
#define GSS_ALPHA_MIN (1.0f / 255.0f)
#define GSS_ALPHA_MAX 0.999f
#define GSS_T_MIN 1e-4f

typedef struct {
  float m[9];
} mat3;

inline mat3 mat3_mul(mat3 a, mat3 b) {
  mat3 r;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      r.m[3 * i + j] = a.m[3 * i] * b.m[j] + a.m[3 * i + 1] * b.m[3 + j] + a.m[3 * i + 2] * b.m[6 + j];
  return r;
}

inline mat3 mat3_transpose(mat3 a) {
  mat3 r;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) r.m[3 * i + j] = a.m[3 * j + i];
  return r;
}

// Rotation matrix of a unit quaternion (w, x, y, z).
inline mat3 quat_to_rotmat(float4 q) {
  const float w = q.x, x = q.y, y = q.z, z = q.w;
  mat3 r;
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

// Gradient on the unit quaternion from the gradient v_r on its rotation matrix.
inline float4 quat_to_rotmat_vjp(float4 q, mat3 v_r) {
  const float w = q.x, x = q.y, y = q.z, z = q.w;
  const float* g = v_r.m;
  float4 v;
  v.x = 2.f * (x * (g[7] - g[5]) + y * (g[2] - g[6]) + z * (g[3] - g[1]));
  v.y = 2.f * (-2.f * x * (g[4] + g[8]) + y * (g[3] + g[1]) + z * (g[6] + g[2]) + w * (g[7] - g[5]));
  v.z = 2.f * (x * (g[3] + g[1]) - 2.f * y * (g[0] + g[8]) + z * (g[7] + g[5]) + w * (g[2] - g[6]));
  v.w = 2.f * (x * (g[6] + g[2]) + y * (g[7] + g[5]) - 2.f * z * (g[0] + g[4]) + w * (g[3] - g[1]));
  return v;
}

// q / max(|q|, 1e-12), as torch's F.normalize: a zero quaternion stays zero (identity rotation below).
inline float4 normalize_quat(float4 q, float* inv_norm) {
  const float n = sqrt(dot(q, q));
  *inv_norm = 1.f / fmax(n, 1e-12f);
  return q * (*inv_norm);
}

// Gradient on the raw quaternion from the gradient on the normalized one.
inline float4 normalize_quat_vjp(float4 qn, float inv_norm, float norm_clamped, float4 v_qn) {
  // Where the norm was clamped the map is q * const; otherwise the tangent projection.
  if (norm_clamped > 0.f) return v_qn * inv_norm;
  return (v_qn - dot(v_qn, qn) * qn) * inv_norm;
}
