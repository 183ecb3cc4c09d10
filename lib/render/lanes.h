// The SIMD width of the per-Gaussian kernels (GSS_LANES in cl/lanes.cl): 16 Gaussians per work-item as the
// lanes of float16 values on a CPU device, where PoCL runs a work-group as a loop and leaves the
// projection's scalar code unvectorized (docs/benchmarks.md); one Gaussian per work-item on a GPU. The
// bits are the same either way. GSS_KERNEL_LANES=1|16 overrides the choice (A/B runs, tests).
#pragma once
#include <cstddef>
#include <string>

#include "runtime/context.h"

namespace gss {

int gaussian_lanes(const Context& ctx);

// The build option that selects `lanes`.
std::string lanes_option(int lanes);

// Launches a lane kernel over n Gaussians on the compute queue. With 16 lanes the work-groups are small and
// fixed: PoCL keeps a work-group's per-item values in stack arrays, which PoCL's own choice of group size
// (thousands of items of kilobytes each) overflows.
void enqueue_lanes(Context& ctx, cl_kernel kernel, const char* name, size_t n, int lanes);

}  // namespace gss
