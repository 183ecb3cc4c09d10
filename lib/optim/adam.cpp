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

// The checks of adam_step_slots on one tensor of `rows` rows, in the calling function's name.
void check_slot_tensor(const char* fn, const Buffer& param, const Buffer& exp_avg, const Buffer& exp_avg_sq,
                       const Buffer& slot, size_t rows, uint32_t width, int step) {
  const size_t count = rows * width;
  if (step < 1) throw Error(std::string(fn) + ": step must be >= 1 (1-based), got " + std::to_string(step));
  if (count > std::numeric_limits<uint32_t>::max())
    throw Error(std::string(fn) + ": count " + std::to_string(count) + " exceeds the 32-bit index range");
  check_size(param, "param", count);
  check_size(exp_avg, "exp_avg", count);
  check_size(exp_avg_sq, "exp_avg_sq", count);
  if (slot.bytes() < rows * sizeof(int32_t)) throw Error(std::string(fn) + ": slot holds fewer than rows ints");
}

// adam_step_slots' per-step scalars.
struct StepScalars {
  float step_size, eps_hat;
};
StepScalars step_scalars(const AdamParams& p, int step) {
  const double bc2 = 1.0 - std::pow(double(p.beta2), step);
  return {adam_step_size(double(p.lr) / (1.0 - std::pow(double(p.beta1), step)), bc2), adam_eps_hat(p.eps, bc2)};
}

void adam_step_slots(Context& ctx, Buffer& param, Buffer& exp_avg, Buffer& exp_avg_sq, const Buffer& grad,
                     const Buffer& slot, size_t rows, uint32_t width, const AdamParams& p, int step) {
  const size_t count = rows * width;
  check_slot_tensor("adam_step_slots", param, exp_avg, exp_avg_sq, slot, rows, width, step);
  if (count == 0) return;
  const double b1 = p.beta1, b2 = p.beta2;
  const auto [step_size, eps_hat] = step_scalars(p, step);
  cl_kernel k = ctx.impl().kernel("adam.cl", "adam_step_slots");
  set_kernel_args(k, param.mem(), exp_avg.mem(), exp_avg_sq.mem(), grad.mem(), slot.mem(), cl_uint(count),
                  cl_uint(width), p.beta1, float(1.0 - b1), p.beta2, float(1.0 - b2), step_size, eps_hat);
  const size_t global = (count + 15) / 16;
  enqueue_kernel(ctx.compute_queue(), k, "adam_step_slots", 1, &global, nullptr);
}

void adam_geometry_slots(Context& ctx, const SlotTensor& means, const SlotTensor& log_scales, const Buffer& slot,
                         size_t rows, int step, const CellCheck* check) {
  for (const SlotTensor* t : {&means, &log_scales})
    check_slot_tensor("adam_geometry_slots", t->param, t->moments.exp_avg, t->moments.exp_avg_sq, slot, rows, 3, step);
  const AdamParams& pm = means.params;
  const AdamParams& ps = log_scales.params;
  if (pm.beta1 != ps.beta1 || pm.beta2 != ps.beta2)
    throw Error("adam_geometry_slots: the means and the log-scales must share beta1 and beta2");
  if (check && check->cell_of->bytes() < rows * sizeof(uint32_t))
    throw Error("adam_geometry_slots: cell_of holds fewer than rows uints");
  if (rows == 0) return;
  const auto [means_step, means_eps] = step_scalars(pm, step);
  const auto [scales_step, scales_eps] = step_scalars(ps, step);
  const double b1 = pm.beta1, b2 = pm.beta2;
  cl_kernel k = ctx.impl().kernel("adam.cl", "adam_geometry_slots");
  set_kernel_args(k, means.param.mem(), means.moments.exp_avg.mem(), means.moments.exp_avg_sq.mem(), means.grad.mem(),
                  means_step, means_eps, log_scales.param.mem(), log_scales.moments.exp_avg.mem(),
                  log_scales.moments.exp_avg_sq.mem(), log_scales.grad.mem(), scales_step, scales_eps, slot.mem(),
                  cl_uint(rows), pm.beta1, float(1.0 - b1), pm.beta2, float(1.0 - b2),
                  check ? check->cell_of->mem() : cl_mem(nullptr), check ? check->bounds->mem() : cl_mem(nullptr),
                  check ? check->dirty->mem() : cl_mem(nullptr));
  const size_t global = (rows + 15) / 16;  // 16 rows a work-item (cl/adam.cl)
  enqueue_kernel(ctx.compute_queue(), k, "adam_geometry_slots", 1, &global, nullptr);
}

}  // namespace gss
