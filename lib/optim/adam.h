// Device Adam optimizer step (cl/adam.cl): the dense update, every element every step, with
// torch.optim.Adam's default formula. The deferred and host-side variants build on the same math.
#pragma once
#include <cstddef>
#include <cstdint>
#include <string>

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

// One Adam step on `count` floats, in place on param, exp_avg and exp_avg_sq (all [count] float):
//   m = b1 m + (1-b1) g;  v = b2 v + (1-b2) g^2;
//   p -= lr / (1 - b1^step) * m / (sqrt(v) / sqrt(1 - b2^step) + eps).
// `step` is 1-based (the step being taken). Enqueued on the compute queue; not waited for.
// Throws gss::Error when step < 1, a buffer is smaller than count floats, or count exceeds 2^32-1.
void adam_step(Context& ctx, Buffer& param, Buffer& exp_avg, Buffer& exp_avg_sq, const Buffer& grad, size_t count,
               const AdamParams& p, int step);

// adam_step on a [rows, width] tensor whose gradient is compact: row r uses grad row slot[r], or zero
// where slot[r] < 0 (slot: [rows] int). The same bits as adam_step on the scattered gradient.
void adam_step_slots(Context& ctx, Buffer& param, Buffer& exp_avg, Buffer& exp_avg_sq, const Buffer& grad,
                     const Buffer& slot, size_t rows, uint32_t width, const AdamParams& p, int step);

}  // namespace gss
