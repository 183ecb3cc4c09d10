#include "optim/adam.h"

#include <cmath>
#include <cstdint>
#include <limits>

#include "gsscale/errors.h"

namespace gss {

AdamState make_adam_state(Context& ctx, size_t count, const std::string& owner) {
  AdamState s{Buffer(ctx, owner, count * sizeof(float)), Buffer(ctx, owner, count * sizeof(float))};
  s.exp_avg.fill_zero();
  s.exp_avg_sq.fill_zero();
  return s;
}

namespace {

void check_size(const Buffer& b, const char* what, size_t count) {
  if (b.bytes() < count * sizeof(float))
    throw Error(std::string("adam_step: ") + what + " holds " + std::to_string(b.bytes()) + " bytes, need " +
                std::to_string(count * sizeof(float)) + " for " + std::to_string(count) + " floats");
}

}  // namespace

void adam_step(Context& ctx, Buffer& param, Buffer& exp_avg, Buffer& exp_avg_sq, const Buffer& grad, size_t count,
               const AdamParams& p, int step) {
  if (step < 1) throw Error("adam_step: step must be >= 1 (1-based), got " + std::to_string(step));
  if (count > std::numeric_limits<uint32_t>::max())
    throw Error("adam_step: count " + std::to_string(count) + " exceeds the 32-bit index range");
  check_size(param, "param", count);
  check_size(exp_avg, "exp_avg", count);
  check_size(exp_avg_sq, "exp_avg_sq", count);
  check_size(grad, "grad", count);
  if (count == 0) return;

  // Bias corrections in double: b2^t stays close to 1 for thousands of steps, and 1 - b2^t computed in
  // float would lose most of its digits early on.
  const double b1 = p.beta1, b2 = p.beta2;
  const double bc1 = 1.0 - std::pow(b1, step);
  const double bc2 = 1.0 - std::pow(b2, step);
  const float step_size = adam_step_size(double(p.lr) / bc1, bc2);
  const float tail_step_size = adam_step_size(double(p.tail_lr) / bc1, bc2);
  if (p.period == 0 || p.head > p.period) throw Error("adam_step: period must be > 0 and head <= period");
  const float eps_hat = adam_eps_hat(p.eps, bc2);

  cl_kernel k = ctx.impl().kernel("adam.cl", "adam_step");
  set_kernel_args(k, param.mem(), exp_avg.mem(), exp_avg_sq.mem(), grad.mem(), cl_uint(count), p.beta1,
                  float(1.0 - b1), p.beta2, float(1.0 - b2), step_size, eps_hat, cl_uint(p.period),
                  cl_uint(p.head), tail_step_size);
  const size_t global = (count + 15) / 16;  // 16 elements a work-item (cl/adam.cl)
  enqueue_kernel(ctx.compute_queue(), k, "adam_step", 1, &global, nullptr);
}

void adam_step_slots(Context& ctx, Buffer& param, Buffer& exp_avg, Buffer& exp_avg_sq, const Buffer& grad,
                     const Buffer& slot, size_t rows, uint32_t width, const AdamParams& p, int step) {
  const size_t count = rows * width;
  if (step < 1) throw Error("adam_step_slots: step must be >= 1 (1-based), got " + std::to_string(step));
  if (count > std::numeric_limits<uint32_t>::max())
    throw Error("adam_step_slots: count " + std::to_string(count) + " exceeds the 32-bit index range");
  check_size(param, "param", count);
  check_size(exp_avg, "exp_avg", count);
  check_size(exp_avg_sq, "exp_avg_sq", count);
  if (slot.bytes() < rows * sizeof(int32_t)) throw Error("adam_step_slots: slot holds fewer than rows ints");
  if (count == 0) return;
  const double b1 = p.beta1, b2 = p.beta2;
  const double bc2 = 1.0 - std::pow(b2, step);
  const float step_size = adam_step_size(double(p.lr) / (1.0 - std::pow(b1, step)), bc2);
  const float eps_hat = adam_eps_hat(p.eps, bc2);
  cl_kernel k = ctx.impl().kernel("adam.cl", "adam_step_slots");
  set_kernel_args(k, param.mem(), exp_avg.mem(), exp_avg_sq.mem(), grad.mem(), slot.mem(), cl_uint(count),
                  cl_uint(width), p.beta1, float(1.0 - b1), p.beta2, float(1.0 - b2), step_size, eps_hat);
  const size_t global = (count + 15) / 16;
  enqueue_kernel(ctx.compute_queue(), k, "adam_step_slots", 1, &global, nullptr);
}

}  // namespace gss
