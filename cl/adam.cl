// Dense Adam step (torch.optim.Adam's function, no amsgrad, no weight decay), in Kingma & Ba's efficient
// order: the bias corrections depend only on the step number, so the host folds them into two scalars
// (lib/optim/adam.h) and each element costs one divide and one square root.

// Contraction into fma would make the rounding depend on the compiler; keep each operation rounded as
// written so every device gives the same bits as the formula's float evaluation order.
#pragma OPENCL FP_CONTRACT OFF

#include "cull_cell.cl"

// Thread mapping: one work-item per 16 consecutive elements (global = ceil(n / 16); items past the end
// return), loaded and stored as float16: on a CPU device these are whole-vector loads and stores, where a
// work-item per element became gathers through the slot map (2.4x slower at 10M rows, docs/benchmarks.md).
// The last, partial group of 16 is done one element at a time with the same operations. Each element is
// read and written by exactly one work-item, and vector operations round element by element as the scalar
// ones do, so the result is deterministic and the same bits as the scalar formula.
//   m = b1 m + (1 - b1) g
//   v = b2 v + (1 - b2) g^2
//   p = p - step_size * (m / (sqrt(v) + eps_hat)),
//   step_size = lr sqrt(1 - b2^t) / (1 - b1^t),  eps_hat = eps sqrt(1 - b2^t)
// eps_hat > 0 (the host keeps it a normal float), so a zero v gives denom = eps_hat, not 0.

// One element i with gradient g and step size lr.
inline void adam_element(__global float* param, __global float* exp_avg, __global float* exp_avg_sq, const uint i,
                         const float g, const float lr, const float beta1, const float one_minus_beta1,
                         const float beta2, const float one_minus_beta2, const float eps_hat)
{
  const float m = beta1 * exp_avg[i] + one_minus_beta1 * g;
  const float v = beta2 * exp_avg_sq[i] + one_minus_beta2 * (g * g);
  exp_avg[i] = m;
  exp_avg_sq[i] = v;
  const float denom = sqrt(v) + eps_hat;
  param[i] = param[i] - lr * (m / denom);
}

// Elements 16 j .. 16 j + 15, the same operations lane by lane.
inline void adam_element16(__global float* param, __global float* exp_avg, __global float* exp_avg_sq, const uint j,
                           const float16 g, const float16 lr, const float beta1, const float one_minus_beta1,
                           const float beta2, const float one_minus_beta2, const float eps_hat)
{
  const float16 m = beta1 * vload16(j, exp_avg) + one_minus_beta1 * g;
  const float16 v = beta2 * vload16(j, exp_avg_sq) + one_minus_beta2 * (g * g);
  vstore16(m, j, exp_avg);
  vstore16(v, j, exp_avg_sq);
  const float16 denom = sqrt(v) + eps_hat;
  vstore16(vload16(j, param) - lr * (m / denom), j, param);
}

__kernel void adam_step(__global float* param,        // [n] updated in place
                        __global float* exp_avg,      // [n] first moment m, updated in place
                        __global float* exp_avg_sq,   // [n] second moment v, updated in place
                        const __global float* grad,   // [n]
                        const uint n,
                        const float beta1, const float one_minus_beta1,
                        const float beta2, const float one_minus_beta2,
                        const float step_size,        // lr sqrt(bias_correction2) / bias_correction1
                        const float eps_hat,          // eps sqrt(bias_correction2)
                        const uint period,            // elements i with i % period >= head use tail_step_size
                        const uint head,              // (SH DC and SH rest share one [N, K, 3] tensor)
                        const float tail_step_size)
{
  const uint j = get_global_id(0), i0 = 16u * j;
  if (i0 >= n) return;
  if (n - i0 < 16u) {
    for (uint i = i0; i < n; ++i)
      adam_element(param, exp_avg, exp_avg_sq, i, grad[i], i % period < head ? step_size : tail_step_size, beta1,
                   one_minus_beta1, beta2, one_minus_beta2, eps_hat);
    return;
  }
  float16 lr = (float16)(step_size);
  if (period > 1) {  // lane k is column (i0 + k) % period: one scalar division, not one per lane
    uint16 col = i0 % period + (uint16)(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
    col = period >= 16u ? select(col, col - period, col >= period) : col % period;
    lr = select((float16)(tail_step_size), lr, col < head);
  }
  adam_element16(param, exp_avg, exp_avg_sq, j, vload16(j, grad), lr, beta1, one_minus_beta1, beta2,
                 one_minus_beta2, eps_hat);
}

// The same update with compact gradients (offload modes): row r of the tensor ([rows, width]) takes its
// gradient from row slot[r] of `grad`, or zero where slot[r] < 0 (not visible this step). Same float
// operations as adam_step on the scattered gradient, so the same bits, without a full-size gradient.
// A group of 16 elements whose rows are all unseen (most of them: few Gaussians are visible) reads no
// gradient; the others gather theirs walking the rows, without a division per element.
__kernel void adam_step_slots(__global float* param,        // [rows * width]
                              __global float* exp_avg,      // [rows * width]
                              __global float* exp_avg_sq,   // [rows * width]
                              const __global float* grad,   // [M * width] compact
                              const __global int* slot,     // [rows] row of grad, -1 = zero gradient
                              const uint n, const uint width,
                              const float beta1, const float one_minus_beta1,
                              const float beta2, const float one_minus_beta2,
                              const float step_size, const float eps_hat)
{
  const uint j = get_global_id(0), i0 = 16u * j;
  if (i0 >= n) return;
  const uint last = min(n, i0 + 16u) - 1u;
  uint row = i0 / width, col = i0 - row * width;
  int seen = 0;
  for (uint r = row; r <= last / width; ++r) seen |= slot[r] >= 0;
  float g[16];
  if (seen)
    for (uint k = 0; k <= last - i0; ++k) {
      const int s = slot[row];
      g[k] = s >= 0 ? grad[(size_t)s * width + col] : 0.f;  // +0: the bits of adam_step's zero gradient
      if (++col == width) {
        col = 0;
        ++row;
      }
    }
  if (last - i0 < 15u) {
    for (uint i = i0; i <= last; ++i)
      adam_element(param, exp_avg, exp_avg_sq, i, seen ? g[i - i0] : 0.f, step_size, beta1, one_minus_beta1,
                   beta2, one_minus_beta2, eps_hat);
    return;
  }
  adam_element16(param, exp_avg, exp_avg_sq, j, seen ? vload16(0, g) : (float16)(0.f), (float16)(step_size),
                 beta1, one_minus_beta1, beta2, one_minus_beta2, eps_hat);
}

// adam_step_slots on the means and the log-scales together, then, where `dirty` is given, the cull index's
// check of the moved rows (check_cell, cl/cull_cell.cl; CullIndex::geometry_moved). One work-item per 16
// rows: 48 floats of each tensor, three float16 of the same operations as adam_step_slots element by
// element, so the same bits. The check reads each row's new values back while they are in cache, so
// after this step the index needs no second pass over the geometry, only the refit of the marked cells.
// (A vector form of the check for 16 rows of one cell found no such runs in training: the index orders its
// cells by scale class before the Morton code, so consecutive ids fall in cells of several classes.)
__kernel void adam_geometry_slots(__global float* means, __global float* means_m, __global float* means_v,
                                  const __global float* v_means,       // [M, 3] compact
                                  const float means_step_size, const float means_eps_hat,
                                  __global float* log_scales, __global float* scales_m, __global float* scales_v,
                                  const __global float* v_log_scales,  // [M, 3] compact
                                  const float scales_step_size, const float scales_eps_hat,
                                  const __global int* slot,            // [rows] row of the gradients, -1 = zero
                                  const uint rows,
                                  const float beta1, const float one_minus_beta1,
                                  const float beta2, const float one_minus_beta2,
                                  const __global uint* cell_of,        // [rows] or null: no check
                                  const __global float4* bounds,       // [cells, 2]
                                  __global uint* dirty)                // [cells]
{
  const uint j = get_global_id(0), r0 = 16u * j;
  if (r0 >= rows) return;
  const uint r1 = min(rows, r0 + 16u);
  int seen = 0;
  for (uint r = r0; r < r1; ++r) seen |= slot[r] >= 0;
  float gm[48], gs[48];
  if (seen)
    for (uint r = r0; r < r1; ++r) {
      const int s = slot[r];
      for (uint k = 0; k < 3u; ++k) {  // +0 where unseen: the bits of adam_step's zero gradient
        gm[3 * (r - r0) + k] = s >= 0 ? v_means[3 * (size_t)s + k] : 0.f;
        gs[3 * (r - r0) + k] = s >= 0 ? v_log_scales[3 * (size_t)s + k] : 0.f;
      }
    }
  if (r1 - r0 == 16u) {
    for (uint q = 0; q < 3u; ++q) {
      adam_element16(means, means_m, means_v, 3u * j + q, seen ? vload16(q, gm) : (float16)(0.f),
                     (float16)(means_step_size), beta1, one_minus_beta1, beta2, one_minus_beta2, means_eps_hat);
      adam_element16(log_scales, scales_m, scales_v, 3u * j + q, seen ? vload16(q, gs) : (float16)(0.f),
                     (float16)(scales_step_size), beta1, one_minus_beta1, beta2, one_minus_beta2, scales_eps_hat);
    }
  } else {
    for (uint i = 3u * r0; i < 3u * r1; ++i) {
      adam_element(means, means_m, means_v, i, seen ? gm[i - 3u * r0] : 0.f, means_step_size, beta1,
                   one_minus_beta1, beta2, one_minus_beta2, means_eps_hat);
      adam_element(log_scales, scales_m, scales_v, i, seen ? gs[i - 3u * r0] : 0.f, scales_step_size, beta1,
                   one_minus_beta1, beta2, one_minus_beta2, scales_eps_hat);
    }
  }
  if (!cell_of) return;
  for (uint r = r0; r < r1; ++r) check_cell(means, log_scales, r, cell_of[r], bounds, dirty);
}
