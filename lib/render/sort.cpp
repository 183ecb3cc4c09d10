#include "render/sort.h"

#include <algorithm>
#include <string>
#include <utility>

#include "render/scan.h"

namespace gss {
namespace {

constexpr int kDigitBits = 8;       // 256 counters per work-item: private memory on a CPU, a spill on a GPU
constexpr size_t kMinSegment = 256;  // shorter segments would make the count table larger than the data

size_t kernel_info(Context& ctx, cl_kernel k, cl_kernel_work_group_info what) {
  size_t v = 0;
  GSS_CL_CHECK(clGetKernelWorkGroupInfo(k, ctx.device().id, what, sizeof(v), &v, nullptr));
  return v;
}

}  // namespace

void radix_sort(Context& ctx, Buffer& keys, Buffer& values, size_t n, int key_bits) {
  if (key_bits < 0 || key_bits > 64) throw Error("radix_sort: key_bits = " + std::to_string(key_bits));
  if (n >= 0xffffffffu) throw Error("radix_sort: n = " + std::to_string(n) + " does not fit uint32 indices");
  if (n <= 1 || key_bits == 0) return;
  const int passes = (key_bits + kDigitBits - 1) / kDigitBits;
  const std::string options = "-DRADIX_BITS=" + std::to_string(kDigitBits);
  cl_kernel histogram = ctx.impl().kernel("sort.cl", "radix_histogram", options);
  cl_kernel scatter = ctx.impl().kernel("sort.cl", "radix_scatter", options);

  // One work-item per segment. The group size is the kernel's preferred multiple (the SIMD width or
  // warp), within what the device allows. A CPU compute unit is one thread walking its work-items in
  // turn, so one group per unit is enough (fewer, longer segments measured fastest on PoCL); a GPU
  // needs several groups per unit to hide latency.
  const size_t max_local = std::min(kernel_info(ctx, histogram, CL_KERNEL_WORK_GROUP_SIZE),
                                    kernel_info(ctx, scatter, CL_KERNEL_WORK_GROUP_SIZE));
  const size_t local = std::max<size_t>(
      1, std::min(kernel_info(ctx, scatter, CL_KERNEL_PREFERRED_WORK_GROUP_SIZE_MULTIPLE), max_local));
  const size_t groups_per_unit = (ctx.device().type & CL_DEVICE_TYPE_CPU) ? 1 : 8;
  const size_t segments_wanted = size_t(std::max<cl_uint>(1, ctx.device().compute_units)) * local * groups_per_unit;
  const size_t seg_len = std::max(kMinSegment, (n + segments_wanted - 1) / segments_wanted);
  const size_t n_segments = (n + seg_len - 1) / seg_len;
  const size_t global = round_up(n_segments, local);
  const size_t table = (size_t(1) << kDigitBits) * n_segments;

  Buffer scratch_keys(ctx, "sort", n * sizeof(cl_ulong));
  Buffer scratch_values(ctx, "sort", n * sizeof(cl_uint));
  Buffer counts(ctx, "sort", table * sizeof(cl_uint));
  Buffer starts(ctx, "sort", (table + 1) * sizeof(cl_uint));

  const uint32_t n32 = uint32_t(n), seg32 = uint32_t(seg_len), nseg32 = uint32_t(n_segments);
  cl_mem src_k = keys.mem(), src_v = values.mem();
  cl_mem dst_k = scratch_keys.mem(), dst_v = scratch_values.mem();
  for (int pass = 0; pass < passes; ++pass) {
    const uint32_t shift = uint32_t(pass * kDigitBits);
    set_kernel_args(histogram, src_k, n32, seg32, nseg32, shift, counts.mem());
    enqueue_kernel(ctx.compute_queue(), histogram, "radix_histogram", 1, &global, &local);
    exclusive_scan(ctx, counts, starts, table);
    set_kernel_args(scatter, src_k, src_v, n32, seg32, nseg32, shift, starts.mem(), dst_k, dst_v);
    enqueue_kernel(ctx.compute_queue(), scatter, "radix_scatter", 1, &global, &local);
    std::swap(src_k, dst_k);
    std::swap(src_v, dst_v);
  }
  if (src_k != keys.mem()) {  // odd pass count: the result is in the scratch pair
    GSS_CL_CHECK(clEnqueueCopyBuffer(ctx.compute_queue(), src_k, keys.mem(), 0, 0, n * sizeof(cl_ulong), 0,
                                     nullptr, nullptr));
    GSS_CL_CHECK(clEnqueueCopyBuffer(ctx.compute_queue(), src_v, values.mem(), 0, 0, n * sizeof(cl_uint), 0,
                                     nullptr, nullptr));
  }
}

}  // namespace gss
