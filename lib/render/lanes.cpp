#include "render/lanes.h"

#include <cstdlib>

#include "core/env.h"
#include "gsscale/errors.h"

namespace gss {

int gaussian_lanes(const Context& ctx) {
  if (const std::string e = env_text("GSS_KERNEL_LANES"); !e.empty()) {
    const int v = std::atoi(e.c_str());
    if (v != 1 && v != 16) throw Error("GSS_KERNEL_LANES must be 1 or 16");
    return v;
  }
  return (ctx.device().type & CL_DEVICE_TYPE_CPU) ? 16 : 1;
}

std::string lanes_option(int lanes) {
  return "-DGSS_LANES=" + std::to_string(lanes);
}

void enqueue_lanes(Context& ctx, cl_kernel kernel, const char* name, size_t n, int lanes) {
  const size_t items = (n + size_t(lanes) - 1) / size_t(lanes);
  if (lanes == 1) {
    enqueue_kernel(ctx.compute_queue(), kernel, name, 1, &items, nullptr);
    return;
  }
  constexpr size_t kGroup = 16;  // 256 Gaussians a work-group
  const size_t global = (items + kGroup - 1) / kGroup * kGroup;
  enqueue_kernel(ctx.compute_queue(), kernel, name, 1, &global, &kGroup);
}

}  // namespace gss
