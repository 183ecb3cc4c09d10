// Stable LSD radix sort of (uint64 key, uint32 value) pairs written in OpenCL. Only the low `key_bits` of the
// keys are sorted on (the rest must be zero), so tile/depth keys cost passes for the bits they use.
#pragma once
#include <cstddef>

#include "runtime/buffer.h"
#include "runtime/context.h"

namespace gss {

// Sorts keys/values in place (using scratch buffers of the same size from the ledger, owner "sort").
// Stable: equal keys keep their input order, so the result is deterministic.
void radix_sort(Context& ctx, Buffer& keys /* [n] ulong */, Buffer& values /* [n] uint */, size_t n, int key_bits);

}  // namespace gss
