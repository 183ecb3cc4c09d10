// Dense Adam step (torch.optim.Adam's function, no amsgrad, no weight decay), in Kingma & Ba's efficient
// order: the bias corrections depend only on the step number, so the host folds them into two scalars
// (lib/optim/adam.h) and each element costs one divide and one square root.

// Contraction into fma would make the rounding depend on the compiler; keep each operation rounded as
// written so every device gives the same bits as the formula's float evaluation order.
#pragma OPENCL FP_CONTRACT OFF

// Thread mapping: one work-item per scalar parameter (the launch is rounded up; items >= n return).
// Each element is read and written by exactly one work-item, so the result is deterministic.
//   m = b1 m + (1 - b1) g
//   v = b2 v + (1 - b2) g^2
//   p = p - step_size * (m / (sqrt(v) + eps_hat)),
//   step_size = lr sqrt(1 - b2^t) / (1 - b1^t),  eps_hat = eps sqrt(1 - b2^t)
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
  const uint i = get_global_id(0);
  if (i >= n) return;
  const float g = grad[i];
  const float m = beta1 * exp_avg[i] + one_minus_beta1 * g;
  const float v = beta2 * exp_avg_sq[i] + one_minus_beta2 * (g * g);
  exp_avg[i] = m;
  exp_avg_sq[i] = v;
  // eps_hat > 0 (the host keeps it a normal float), so a zero v gives denom = eps_hat, not 0.
  const float denom = sqrt(v) + eps_hat;
  const float lr = i % period < head ? step_size : tail_step_size;
  param[i] = param[i] - lr * (m / denom);
}

// The same update with compact gradients (offload modes): row r of the tensor ([rows, width]) takes its
// gradient from row slot[r] of `grad`, or zero where slot[r] < 0 (not visible this step). Same float
// operations as adam_step on the scattered gradient, so the same bits, without a full-size gradient.
// Thread mapping: one work-item per scalar parameter. The row of element i is i / width; the kernels for
// widths 3 and 4 (means, log-scales, quaternions) divide by a constant, which compiles to a multiply and a
// shift instead of a vector of integer divisions (the generic kernel's largest cost on a CPU device).
inline void adam_slot_element(__global float* param, __global float* exp_avg, __global float* exp_avg_sq,
                              const __global float* grad, const __global int* slot, const uint i,
                              const uint row, const uint col, const uint width,
                              const float beta1, const float one_minus_beta1,
                              const float beta2, const float one_minus_beta2,
                              const float step_size, const float eps_hat)
{
  const int s = slot[row];
  const float g = s >= 0 ? grad[(size_t)s * width + col] : 0.f;
  const float m = beta1 * exp_avg[i] + one_minus_beta1 * g;
  const float v = beta2 * exp_avg_sq[i] + one_minus_beta2 * (g * g);
  exp_avg[i] = m;
  exp_avg_sq[i] = v;
  const float denom = sqrt(v) + eps_hat;
  param[i] = param[i] - step_size * (m / denom);
}

#define ADAM_STEP_SLOTS(NAME, WIDTH_EXPR)                                                                   \
  __kernel void NAME(__global float* param,        /* [rows * width] */                                   \
                     __global float* exp_avg,      /* [rows * width] */                                   \
                     __global float* exp_avg_sq,   /* [rows * width] */                                   \
                     const __global float* grad,   /* [M * width] compact */                              \
                     const __global int* slot,     /* [rows] row of grad, -1 = zero gradient */           \
                     const uint n, const uint width_arg,                                                  \
                     const float beta1, const float one_minus_beta1,                                      \
                     const float beta2, const float one_minus_beta2,                                      \
                     const float step_size, const float eps_hat)                                          \
  {                                                                                                        \
    const uint i = get_global_id(0);                                                                       \
    if (i >= n) return;                                                                                    \
    const uint width = (WIDTH_EXPR);                                                                       \
    adam_slot_element(param, exp_avg, exp_avg_sq, grad, slot, i, i / width, i % width, width, beta1,       \
                      one_minus_beta1, beta2, one_minus_beta2, step_size, eps_hat);                        \
  }

ADAM_STEP_SLOTS(adam_step_slots, width_arg)
ADAM_STEP_SLOTS(adam_step_slots3, 3u)
ADAM_STEP_SLOTS(adam_step_slots4, 4u)
