// Exclusive prefix sum of uint32 values on the device (deterministic: integer arithmetic, fixed blocking).
#pragma once
#include <cstddef>
#include <cstdint>

#include "runtime/buffer.h"
#include "runtime/context.h"

namespace gss {

// out[i] = sum(in[0..i)), for i in [0, n]: `out` holds n + 1 values, out[n] is the total. `in` and `out`
// may not alias. Enqueued on the compute queue; returns without waiting.
void exclusive_scan(Context& ctx, const Buffer& in /* [n] uint */, Buffer& out /* [n + 1] uint */, size_t n);

}  // namespace gss
