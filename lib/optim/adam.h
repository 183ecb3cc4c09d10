// Device Adam optimizer step (cl/adam.cl): the dense update, every element every step. The function is
// torch.optim.Adam's default (eps added to the bias-corrected sqrt(v)); the evaluation order is Kingma &
// Ba's "more efficient" one (Adam paper, end of §2), with the bias corrections folded into two per-step
// scalars so each element costs one divide and one square root:
//   lr / (1 - b1^t) * m / (sqrt(v) / sqrt(1 - b2^t) + eps)  ==  step_size_t * m / (sqrt(v) + eps_hat_t),
//   step_size_t = lr sqrt(1 - b2^t) / (1 - b1^t),   eps_hat_t = eps sqrt(1 - b2^t).
// (The paper's epsilon-hat is a constant; scaling eps keeps torch's function.) It rounds differently from
// torch's order (ulps), not to a different function. The host Adam (deferred_adam.h), its exact replay
// included, runs the same order, and a replayed move costs these divides and square roots.
#pragma once
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <string>

#include "render/cull_cell.h"
#include "runtime/buffer.h"
#include "runtime/context.h"

namespace gss {

struct AdamParams {
  float lr;
  float beta1 = 0.9f, beta2 = 0.999f, eps = 1e-15f;
  // A second learning rate inside one tensor: element i uses tail_lr when i % period >= head. The SH
  // coefficients [N, K, 3] use it for DC (head 3 of period 3K) against the higher bands. Off by default.
  uint32_t period = 1, head = 1;
  float tail_lr = 0.f;
};

// The two moment buffers of one parameter tensor.
struct AdamState {
  Buffer exp_avg;     // [count] first moment
  Buffer exp_avg_sq;  // [count] second moment
};

// Zero-initialized moments for `count` floats, recorded in the ledger under `owner`.
AdamState make_adam_state(Context& ctx, size_t count, const std::string& owner);

// The per-step scalars of the update, rounded once from double (host and device use these, so they see
// the same floats). lr_over_bc1 = lr / (1 - b1^t) in double, bc2 = 1 - b2^t.
inline float adam_step_size(double lr_over_bc1, double bc2) { return float(lr_over_bc1 * std::sqrt(bc2)); }
// eps sqrt(1 - b2^t), never below the smallest normal float: a zero or flushed denormal eps_hat would
// turn a never-touched element's 0 / eps_hat into NaN.
inline float adam_eps_hat(float eps, double bc2) {
  return std::max(float(double(eps) * std::sqrt(bc2)), std::numeric_limits<float>::min());
}

// One Adam step on `count` floats, in place on param, exp_avg and exp_avg_sq (all [count] float):
//   m = b1 m + (1-b1) g;  v = b2 v + (1-b2) g^2;
//   p -= step_size * (m / (sqrt(v) + eps_hat))   (adam_step_size, adam_eps_hat below).
// `step` is 1-based (the step being taken). Enqueued on the compute queue; not waited for.
// Throws gss::Error when step < 1, a buffer is smaller than count floats, or count exceeds 2^32-1.
void adam_step(Context& ctx, Buffer& param, Buffer& exp_avg, Buffer& exp_avg_sq, const Buffer& grad, size_t count,
               const AdamParams& p, int step);

// adam_step on a [rows, width] tensor whose gradient is compact: row r uses grad row slot[r], or zero
// where slot[r] < 0 (slot: [rows] int). The same bits as adam_step on the scattered gradient.
void adam_step_slots(Context& ctx, Buffer& param, Buffer& exp_avg, Buffer& exp_avg_sq, const Buffer& grad,
                     const Buffer& slot, size_t rows, uint32_t width, const AdamParams& p, int step);

// One [rows, width] tensor of adam_step_slots: its parameters, moments, compact gradient and rate.
struct SlotTensor {
  Buffer& param;
  AdamState& moments;
  const Buffer& grad;
  AdamParams params;
};

// adam_step_slots on the means and the log-scales ([rows, 3] each, sharing the slot map) in one pass, and,
// with `check`, the cull index's check of every moved row: the same bits, and the same marked cells, as
// the two adam_step_slots calls followed by the index's own pass over the geometry (cull_check).
void adam_geometry_slots(Context& ctx, const SlotTensor& means, const SlotTensor& log_scales, const Buffer& slot,
                         size_t rows, int step, const CellCheck* check);

}  // namespace gss
