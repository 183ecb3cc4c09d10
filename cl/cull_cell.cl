// The cull index's test of one moved Gaussian against its cell's bounds (cl/cull.cl builds and refits the
// bounds): cull_check runs it over every Gaussian after an optimizer step, and adam_geometry_slots
// (cl/adam.cl) runs it on the rows it has just moved, so that step needs no second pass over the geometry.
// Comparisons only, no arithmetic: the same decisions in any program, contracted or not.

// Bit tests instead of isfinite/isnan: -cl-fast-relaxed-math may assume finite values and fold those away.
inline bool finite_bits(float x) { return (as_uint(x) & 0x7f800000u) != 0x7f800000u; }
inline bool nan_bits(float x) { return (as_uint(x) & 0x7fffffffu) > 0x7f800000u; }

// Marks cell c (bounds[2c] = box low and log-scale limit, bounds[2c + 1] = box high and `always`) dirty when
// Gaussian g, with a finite mean, left the box or a log-scale of it passed the limit. A cell that passes
// every view anyway (always) is left alone, without reading the log-scales.
inline void check_cell(const __global float* means, const __global float* log_scales, uint g, uint c,
                       const __global float4* bounds, __global uint* dirty) {
  const float3 m = vload3(g, means);
  if (!finite_bits(m.x) || !finite_bits(m.y) || !finite_bits(m.z)) return;
  const float4 l = bounds[2 * c], u = bounds[2 * c + 1];
  if (u.w > 0.5f) return;
  const float3 ls = vload3(g, log_scales);
  const float lim = l.w;
  if (m.x < l.x || m.y < l.y || m.z < l.z || m.x > u.x || m.y > u.y || m.z > u.z || ls.x > lim || ls.y > lim ||
      ls.z > lim)
    dirty[c] = 1u;
}
