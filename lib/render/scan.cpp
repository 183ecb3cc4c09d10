#include "render/scan.h"

#include <algorithm>

namespace gss {
namespace {

bool is_cpu(Context& ctx) { return (ctx.device().type & CL_DEVICE_TYPE_CPU) != 0; }

// Work-group size: a CPU compute unit is one thread that runs a group's work-items in turn and pays for
// every barrier region, so the vector width (the kernel's preferred multiple) is best there; a GPU gets
// larger groups, within what the device allows for the kernel.
size_t group_size(Context& ctx, cl_kernel k) {
  size_t wg = 0, multiple = 1;
  GSS_CL_CHECK(clGetKernelWorkGroupInfo(k, ctx.device().id, CL_KERNEL_WORK_GROUP_SIZE, sizeof(wg), &wg, nullptr));
  GSS_CL_CHECK(clGetKernelWorkGroupInfo(k, ctx.device().id, CL_KERNEL_PREFERRED_WORK_GROUP_SIZE_MULTIPLE,
                                        sizeof(multiple), &multiple, nullptr));
  const size_t want = is_cpu(ctx) ? std::max<size_t>(multiple, 1) : size_t(256);
  return std::max<size_t>(1, std::min({wg, ctx.device().max_work_group_size, want}));
}

// Elements per work-item: enough to amortize the group scan, few enough that every compute unit gets
// several blocks when n is large. On a GPU long runs would break coalescing, so they stay short.
uint32_t items_per_work_item(Context& ctx, size_t n, size_t local) {
  const size_t groups_wanted = std::max<size_t>(1, size_t(ctx.device().compute_units) * 4);
  const size_t per = n / (groups_wanted * local);
  return static_cast<uint32_t>(std::clamp<size_t>(per, 1, is_cpu(ctx) ? 512 : 32));
}

}  // namespace

void exclusive_scan(Context& ctx, const Buffer& in, Buffer& out, size_t n) {
  if (n >= 0xffffffffu) throw Error("exclusive_scan: n = " + std::to_string(n) + " does not fit uint32 indices");
  cl_kernel sums = ctx.impl().kernel("scan.cl", "scan_block_sums");
  cl_kernel apply = ctx.impl().kernel("scan.cl", "scan_block_apply");
  const size_t local = std::min(group_size(ctx, sums), group_size(ctx, apply));
  const uint32_t per_item = items_per_work_item(ctx, n, local);
  const size_t block = local * per_item;
  const size_t n_blocks = n / block + 1;  // blocks cover indices [0, n]
  const uint32_t n32 = static_cast<uint32_t>(n);
  const LocalBytes scratch{local * sizeof(uint32_t)};
  const size_t global = n_blocks * local;

  if (n_blocks == 1) {
    set_kernel_args(apply, in.mem(), n32, per_item, in.mem(), uint32_t(0), out.mem(), scratch);
    enqueue_kernel(ctx.compute_queue(), apply, "scan_block_apply", 1, &global, &local);
    return;
  }
  Buffer block_sums(ctx, "scan", n_blocks * sizeof(uint32_t));
  Buffer block_offsets(ctx, "scan", (n_blocks + 1) * sizeof(uint32_t));
  set_kernel_args(sums, in.mem(), n32, per_item, block_sums.mem(), scratch);
  enqueue_kernel(ctx.compute_queue(), sums, "scan_block_sums", 1, &global, &local);
  exclusive_scan(ctx, block_sums, block_offsets, n_blocks);
  set_kernel_args(apply, in.mem(), n32, per_item, block_offsets.mem(), uint32_t(1), out.mem(), scratch);
  enqueue_kernel(ctx.compute_queue(), apply, "scan_block_apply", 1, &global, &local);
}

}  // namespace gss
